"""``make demo``: the paper's experiment end to end on the simulated rig, a calibration of
what the disk reads, and a check of it on a protocol it was not fitted to.

Usage::

    python -m ctr_rig_driver.demo                 # 0 -> 360 -> 0 deg, 1 deg steps, 3 repetitions
    python -m ctr_rig_driver.demo --step 10       # any experiment option passes to the paper run

1. The paper's protocol: model node, simulated rig (the paper's hysteresis and friction
   noise) and recorder, the bag analysed (``experiment``).
2. ``calibrate`` on that bag: the G scale and a reading model, written as
   ``calibrated.yaml`` beside it (``--write-config``).
3. The minor-loops protocol (reversals inside the range, down to 4 deg) on the same rig
   with the next noise seed, the model node given ``calibrated.yaml`` alone
   (``--model-config``), into ``minor_loops/``; then both errors on it: the elastic
   twist's and the predicted reading's (the ``/ctr/model/disk_reading`` in the bag), with
   ``model -/+ h`` calibrated on the paper run beside them.
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

from .analysis.calibration import calibrate_steps, model_twist
from .analysis.reading_calibration import fit_reading, run_from_steps, run_metadata, write_parameter_file
from .analysis.steps import extract_steps, read_experiment_bag
from .experiment import cli as experiment
from .sim.parameters import plant_overrides

from ctr_model.params import default_params_file, load_tube_set
from ctr_msgs_py import contract

DESCRIPTIONS = {
    'fig8': 'model twist vs input (line), forward readings averaged (dots)  [Fig. 8]',
    'fig9': 'forward vs reverse readings, largest difference annotated    [Fig. 9]',
    'centerline': 'the predicted shape at 4 inputs, true to scale, tube diameters',
    'calibration': 'residuals: elastic model, model -/+ h fit, reading model fit',
    'csv': 'one row per step: input, direction, leg, reading, model, predicted reading',
    'summary': 'loop width, model errors per repetition and leg, reading prediction, ...',
}


def _errors(values) -> str:
    e = np.degrees(np.asarray(values, dtype=float))
    e = e[np.isfinite(e)]
    return f'RMS {np.sqrt(np.mean(e ** 2)):.2f} deg, largest {np.max(np.abs(e)):.2f} deg'


def _run(argv: list[str], what: str) -> tuple[int, dict]:
    result: dict = {}
    status = experiment.main(argv, result=result)
    if status != 0 or result.get('summary') is None or result.get('output') is None:
        out = result.get('output')
        print(f'demo: the {what} failed (status {status})' + (f'; see {out}/logs/' if out else ''),
              file=sys.stderr)
        return status or 1, result
    return 0, result


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    started = time.monotonic()
    ns = experiment.parse_args(argv)
    config = Path(ns.config) if ns.config else default_params_file()
    seed = int(plant_overrides(ns.plant_param).get('seed', 0)) if ns.bringup else 0
    print('demo: the twist experiment of Bai & Xing (ROBIO 2012) on the simulated rig: '
          'input 0 -> 360 -> 0 deg, model node + rig driver + recorder', flush=True)
    status, paper = _run(argv, 'paper run')
    if status:
        return status
    out = Path(paper['output']).resolve()
    summary = paper['summary']
    print()
    print(f'demo: paper run done. Outputs in {out}/')
    print(f'  {"bag/":22s} rosbag2 bag (MCAP), every topic under /ctr and /diagnostics')
    for kind, name in summary['outputs'].items():
        print(f'  {name:22s} {DESCRIPTIONS.get(kind, "")}')
    print(f'  {"experiment.json":22s} protocol, options, timing, resets;  logs/: the nodes\' output')

    # 2. calibrate the reading model on the paper run
    tubes = load_tube_set(config)
    bag = out / 'bag'
    paper_steps = extract_steps(read_experiment_bag(bag), tubes)
    half_width = calibrate_steps(paper_steps, tubes)
    calibration = fit_reading(tubes, [run_from_steps(paper_steps, str(bag), run_metadata(bag))])
    calibrated = write_parameter_file(out / 'calibrated.yaml', config, calibration, tubes)
    fit = calibration.fit
    print()
    print(f'demo: calibrated on the paper run (plant seed {seed}): G scale '
          f'{fit.shear_modulus_scale:.4f} +/- {fit.shear_modulus_scale_uncertainty:.4f}, reading '
          f'model {calibration.kind} ({fit.model.size} plays), RMS {math.degrees(fit.rms_elastic):.2f} '
          f'-> {math.degrees(fit.rms):.2f} deg; written to {calibrated}')

    # 3. a protocol it was not fitted to, on another seed
    check = ['--protocol', 'minor-loops', '--model-config', str(calibrated),
             '--output', str(out / 'minor_loops'), '--progress', ns.progress,
             '--publish-rate', repr(ns.publish_rate)]
    if ns.config:
        check += ['--config', ns.config]
    if ns.bringup:
        check += ['--plant-param', f'seed={seed + 1}']
    else:
        check += ['--no-bringup']
    print()
    print(f'demo: minor-loops check with the calibrated model (plant seed {seed + 1})', flush=True)
    status, minor = _run(check, 'minor-loops check')
    if status:
        return status
    steps = extract_steps(read_experiment_bag(out / 'minor_loops' / 'bag'), tubes)
    sel = steps.settled
    plus_minus_h = (model_twist(tubes, steps.input, float(np.median(steps.translation)),
                                half_width.shear_modulus_scale)
                    - steps.direction * half_width.hysteresis_half_width)
    print()
    print(f'demo: minor-loops check ({int(sel.sum())} settled steps, plant seed {seed + 1}): '
          'reading minus')
    print(f'  {"elastic model (" + contract.MODEL_DISTAL_TWIST + ")":46s}{_errors(steps.error)}')
    print(f'  {"model -/+ h (calibrated on the paper run)":46s}'
          f'{_errors(np.where(sel, steps.reading - plus_minus_h, np.nan))}')
    prediction = minor['summary']['reading_prediction']
    if prediction['rms_deg'] is not None:
        print(f'  {"reading model (" + contract.MODEL_DISK_READING + ")":46s}RMS {prediction["rms_deg"]:.2f} '
              f'deg, largest {prediction["max_abs_deg"]:.2f} deg ({prediction["samples"]} steps)')
    else:
        print(f'  reading model: no {contract.MODEL_DISK_READING} in the bag (the model node does not '
              'publish it)')
    print()
    print(f'demo: done in {time.monotonic() - started:.0f} s. Outputs in {out}/ and '
          f'{out / "minor_loops"}/')
    return 0


if __name__ == '__main__':
    sys.exit(main())
