#!/usr/bin/env python3
"""An accuracy study, not a benchmark: how well each model predicts what the disk reads, on
protocols it was not fitted to. It times nothing.

Offline (the simulated rig's plant and the mechanics core played in this process, no nodes,
no bag), for each of the
plant's two hysteresis mechanisms: calibrate on a paper run (plant seed 0) as ``calibrate``
does (the G scale and ``model -/+ h``; the G scale and a reading model), then predict runs
on another seed (1): the paper protocol again, minor-loops and a random walk (protocol
seed 7). Prints reading - prediction, RMS and largest, in degrees, for the elastic model
(scale 1), ``model -/+ h`` and the reading model (``auto``, and Prandtl-Ishlinskii alone).

    python studies/reading_prediction.py [--random-seed 7] [--plant-seed 1]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tests'))
import worktree  # noqa: E402,F401  (tests/worktree.py: the working tree's packages first)

from ctr_model.reading import readings_along, relaxed_state  # noqa: E402
from ctr_model.params import load_tube_set  # noqa: E402
from ctr_rig_driver.analysis.calibration import fit, model_twist  # noqa: E402
from ctr_rig_driver.analysis.reading_calibration import CalibrationRun, fit_reading  # noqa: E402
from ctr_rig_driver.analysis.steps import _directions  # noqa: E402
from ctr_rig_driver.experiment.protocol import Protocol  # noqa: E402
from ctr_rig_driver.sim.parameters import PlantParameters  # noqa: E402
from ctr_rig_driver.sim.plant import RigPlant, sweep_readings  # noqa: E402


def inputs(**protocol) -> np.ndarray:
    return np.array([x for _, x, _ in Protocol(**protocol).steps()])


def readings(x, seed, mechanism):
    plant = RigPlant(PlantParameters(seed=seed, rotation_rate=1000.0, hysteresis_model=mechanism))
    return sweep_readings(plant, x)


def errors(prediction, measured) -> tuple[float, float]:
    """(RMS, largest) of reading - prediction, deg."""
    e = np.degrees(measured - prediction)
    return float(np.sqrt(np.mean(e ** 2))), float(np.max(np.abs(e)))


def table(plant_seed: int = 1, random_seed: int = 7) -> list[dict]:
    """One row per plant mechanism and protocol: (RMS, largest) in deg of each model's
    prediction, ``auto_kind`` the form the reading model's auto fit chose.
    """
    tubes = load_tube_set(ROOT / 'config' / 'rig.yaml')
    protocols = {'paper': inputs(), 'minor-loops': inputs(kind='minor-loops'),
                 'random': inputs(kind='random', seed=random_seed)}
    rows = []
    for mechanism in ('prandtl_ishlinskii', 'moment_friction'):
        paper = protocols['paper']
        calibration = readings(paper, 0, mechanism)
        half = fit(tubes, paper, _directions(paper)[0], calibration)
        run = CalibrationRun(paper, calibration, 0.0)
        fits = {'auto': fit_reading(tubes, [run]),
                'pi': fit_reading(tubes, [run], 'prandtl_ishlinskii')}
        for name, x in protocols.items():
            measured = readings(x, plant_seed, mechanism)
            row = {'plant': mechanism, 'protocol': name,
                   'elastic': errors(model_twist(tubes, x), measured),
                   'half_width': errors(model_twist(tubes, x, 0.0, half.shear_modulus_scale)
                                        - _directions(x)[0] * half.hysteresis_half_width,
                                        measured),
                   'auto_kind': fits['auto'].kind}
            for key in ('auto', 'pi'):
                cal = fits[key]
                path = model_twist(tubes, x, 0.0, cal.shear_modulus_scale)
                model = cal.fit.model
                predicted = readings_along(model, relaxed_state(model, path[0]), path)[0]
                row[key] = errors(predicted, measured)
            rows.append(row)
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--random-seed', type=int, default=7)
    parser.add_argument('--plant-seed', type=int, default=1)
    ns = parser.parse_args()
    print('reading - prediction, RMS / largest (deg); calibrated on a paper run, plant seed 0; '
          f'predicted on plant seed {ns.plant_seed}')
    print('| plant | protocol | elastic model | model -/+ h | reading model (auto) | '
          'Prandtl-Ishlinskii alone |')
    print('|---|---|---|---|---|---|')
    started = time.perf_counter()

    def cell(pair):
        return f'{pair[0]:5.2f} / {pair[1]:5.2f}'
    for row in table(ns.plant_seed, ns.random_seed):
        print(f"| {row['plant']} | {row['protocol']} | {cell(row['elastic'])} | "
              f"{cell(row['half_width'])} | {cell(row['auto'])} ({row['auto_kind']}) | "
              f"{cell(row['pi'])} |")
    print(f'{time.perf_counter() - started:.1f} s on this machine')
    return 0


if __name__ == '__main__':
    sys.exit(main())
