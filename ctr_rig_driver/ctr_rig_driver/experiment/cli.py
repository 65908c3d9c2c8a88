"""Run a twist experiment: bring the system up, drive the protocol, record, analyse.

Usage::

    experiment                                                # the default: 0 -> 360 -> 0 deg, 1 deg, 3 reps
    experiment --step 30 --repetitions 1 --output runs/quick
    experiment --plant-param hysteresis_width=0 --plant-param friction_noise=0
    experiment --protocol minor-loops --model-config runs/cal/calibrated.yaml --plant-param seed=1
    experiment --protocol random --protocol-seed 7 --reversals 20
    experiment --no-bringup                                   # nodes already running (real rig, ros2 launch)
    experiment --manual --step 10 --repetitions 1             # a hand-operated rig: type the disk readings
    experiment --tip-mass 0.02 --gravity 0 -9.81 0            # under a dead tip load (experiment.load)
    experiment --tip-wrench 0 -0.1 0 0 0 0.005                # the load as its wrench (N, N m)

Protocols (``protocol``): ``paper`` (start -> end -> start, ``--range``), ``minor-loops``
(turning points 0, 180, 90, 270, 150, 210, 170, 190, 176, 184, 180, 360, 0 deg) and
``random`` (a seeded walk, leg amplitudes drawn from 2 to 90 deg), all in ``--step``
degrees. ``--protocol-seed`` is the walk's; the simulated rig's noise has its own
(``--plant-param seed=N``).

Configurations: ``--config`` is the rig's (the simulated rig's "true" tubes) and the
analysis's base; ``--model-config`` (e.g. the file ``calibrate --write-config`` wrote) goes
to the model node alone, so a run tests a model against a rig it was not built from; the
analysis takes its model side from it too (also with ``--no-bringup``).

What it does:

1. Bring-up (unless ``--no-bringup``): the model node and the rig driver, each its own
   process with the parameter file (``--config``, default config/rig.yaml) and, for the
   simulated rig, the ``--plant-param`` overrides. Always: the recorder writing
   ``<output>/bag`` (rosbag2, MCAP). Their output goes to ``<output>/logs/``. It waits
   (with a timeout) until the nodes subscribe to the command topics and the recorder has
   subscribed to the commands, the rig's readings and the model's twist.
2. Protocol: a loaded run first publishes its tip wrench on ``/ctr/tip_wrench`` and waits
   until the model node has echoed it and the simulated rig shows it (``apply_load``); then
   translation ``--translation`` on ``/ctr/inner_translation/command``; then the
   rig's ``~/reset`` and the model's ``~/reset_history`` (both start from one relaxed state);
   then per repetition the protocol's inputs in ``--step`` degrees on
   ``/ctr/inner_rotation/command`` (std_msgs/Float64, or ``--command-topic joint_commands``:
   a sensor_msgs/JointState naming both joints), with the contract's COMMAND_QOS, the ROS
   default profile: exactly what ``ros2 topic pub`` sends. After each command it waits until
   the rig has settled on the input (``ctr_rig_driver.rig``: on the input within half a
   degree and at rest) and the disk reading has been the same for ``--settle-samples``
   consecutive samples, the last one after that joint state; then ``--dwell`` s more. A
   step that does not settle within ``--settle-timeout`` s is counted and the protocol goes
   on (the analysis marks it unsettled).
3. Take-down: SIGINT to the model node and the rig driver, wait; then SIGINT to the
   recorder, which drains and closes the bag (every message it received is in it).
4. Analysis (unless ``--no-analyze``): ``ctr_rig_driver.analysis`` on the bag, into the
   output folder: twist.csv, summary.json, the plots; the headline numbers on stdout.

With ``--manual`` (``experiment.manual``) a person is the rig: no rig driver is started;
at each step the runner commands the input, says what to set and publishes the disk
reading typed in on the rig's topics, so steps 3 and 4 are the same.

The simulated rig's hysteresis and noise are rate-independent, so the bring-up runs the
indexer fast (``plant.rotation_rate`` 20 rad/s) and the driver at ``--publish-rate``
500 Hz unless told otherwise: a 1 degree step then settles in about two samples.

Output: a new folder per run, ``runs/<YYYYmmdd-HHMMSS>/`` or ``--output``; an existing
``--output`` is refused (one line, exit 2). It holds ``bag/``, ``logs/``,
``experiment.json`` (protocol, options, timing, faults) and the analysis outputs.

Exit status: 0 done; 1 the system failed (a node exited, no rig readings); 2 usage error;
130 interrupted (Ctrl-C or SIGTERM: the protocol stops, everything is taken down, the bag
is closed and left for ``analyze``).
"""
from __future__ import annotations

import argparse
import sys

from ctr_msgs_py import contract
from ctr_msgs_py.node import StopRequest

from .errors import EXIT_USAGE, UsageError
from .protocol import DEFAULT_REVERSALS, MINOR_LOOP_TURNS, PROTOCOLS
from .run import DEFAULT_PUBLISH_RATE
from .session import run

__all__ = ['build_parser', 'parse_args', 'main']


def _range(text: str) -> tuple[float, float]:
    parts = text.replace(',', ':').split(':')
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected END or START:END in degrees, got {text!r}')
    if len(values) == 1:
        return 0.0, values[0]
    if len(values) == 2:
        return values[0], values[1]
    raise argparse.ArgumentTypeError(f'expected END or START:END in degrees, got {text!r}')


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='experiment',
        description="Run a twist experiment (by default the paper's: 0 -> 360 deg CCW and "
                    'back, 3 repetitions) on the simulated rig or a real one, record it as a '
                    'rosbag2 bag and analyse it.')
    g = p.add_argument_group('protocol')
    g.add_argument('--protocol', choices=PROTOCOLS, default='paper',
                   help='paper (default): START -> END and back; minor-loops: turning points '
                        f'{", ".join(str(t) for t in MINOR_LOOP_TURNS)} deg; random: a seeded '
                        'walk with leg amplitudes from 2 to 90 deg')
    g.add_argument('--step', type=float, default=1.0, metavar='DEG',
                   help='input step, degrees (default 1)')
    g.add_argument('--range', type=_range, default=None, metavar='[START:]END',
                   help='input range, degrees (default 0:360); paper: each repetition goes '
                        'START -> END and back; random: the walk stays inside it')
    g.add_argument('--repetitions', type=int, default=None, metavar='N',
                   help='default 3 for paper, 1 otherwise')
    g.add_argument('--protocol-seed', type=int, default=None, metavar='N',
                   help='seed of the random walk (default 0; the rig\'s noise: --plant-param seed=)')
    g.add_argument('--reversals', type=int, default=None, metavar='N',
                   help=f'reversals of the random walk (default {DEFAULT_REVERSALS})')
    g.add_argument('--translation', type=float, default=0.0, metavar='M',
                   help='inner tube translation during the sweep, m (default 0)')
    g.add_argument('--dwell', type=float, default=0.0, metavar='S',
                   help='extra wait after each step has settled, s (default 0)')
    g.add_argument('--settle-timeout', type=float, default=5.0, metavar='S',
                   help='give up waiting for a step to settle after this long, s (default 5)')
    g.add_argument('--settle-samples', type=int, default=2, metavar='N',
                   help='consecutive equal disk readings that make a reading steady (default 2)')
    g.add_argument('--tip-mass', type=float, default=None, metavar='KG',
                   help='a dead load: a mass hung on the tip, kg (with --gravity: its weight is '
                        f'the wrench published on {contract.TIP_WRENCH} before the protocol)')
    g.add_argument('--gravity', type=float, nargs=3, default=None, metavar=('GX', 'GY', 'GZ'),
                   help='gravity in the base frame, m/s^2 (no default: it depends on how the rig '
                        "is mounted); also the nodes' gravity on the tubes that have a density")
    g.add_argument('--tip-wrench', type=float, nargs=6, default=None,
                   metavar=('FX', 'FY', 'FZ', 'MX', 'MY', 'MZ'),
                   help='a dead load given as its wrench: the force at the tip (N) and the moment '
                        'about it (N m), base frame')
    g.add_argument('--command-topic', choices=('rotation', 'joint_commands'), default='rotation',
                   help=f'publish inputs as Float64 on {contract.ROTATION_COMMAND} (default) '
                        f'or as JointState on {contract.JOINT_COMMANDS}')
    o = p.add_argument_group('output')
    o.add_argument('--output', '-o', default=None, metavar='DIR',
                   help='output folder, must not exist (default runs/<YYYYmmdd-HHMMSS>)')
    o.add_argument('--no-analyze', dest='analyze', action='store_false',
                   help='record only; run "analyze <output>/bag" later')
    o.add_argument('--progress', choices=('auto', 'bar', 'lines', 'off'), default='auto',
                   help='progress display on stderr (default: a bar on a terminal, else lines)')
    s = p.add_argument_group('system')
    s.add_argument('--config', default=None, metavar='YAML',
                   help='parameter file for the rig and the analysis, and for the model node '
                        'unless --model-config (default config/rig.yaml)')
    s.add_argument('--model-config', default=None, metavar='YAML',
                   help='parameter file for the model node alone (e.g. from calibrate '
                        '--write-config); the analysis\'s model side')
    s.add_argument('--no-bringup', dest='bringup', action='store_false',
                   help='do not start the model node and rig driver: use the running ones '
                        '(real rig, ros2 launch); the recorder is still started')
    s.add_argument('--manual', action='store_true',
                   help='a hand-operated rig: start the model node and the recorder but no '
                        'simulated rig; at each step say what to set and read the disk reading '
                        'typed in degrees (one per line from a pipe); u: the previous step '
                        'again, q: stop (experiment.manual)')
    s.add_argument('--plant-param', action='append', default=[], metavar='NAME=VALUE',
                   help='simulated rig parameter (plant.NAME), repeatable, e.g. '
                        'hysteresis_width=0, friction_noise=0, seed=3, shear_modulus_scale=0.9')
    s.add_argument('--publish-rate', type=float, default=DEFAULT_PUBLISH_RATE, metavar='HZ',
                   help=f'simulated rig publish rate, Hz (default {DEFAULT_PUBLISH_RATE:g})')
    s.add_argument('--on-fault', choices=('stop', 'resume'), default='stop',
                   help='when a node the runner started dies (or, with --no-bringup, the rig '
                        'goes silent): stop, keeping the bag up to the fault (default), or '
                        'restart it (wait for the rig) and resume at the step it was on')
    s.add_argument('--fault-timeout', type=float, default=60.0, metavar='S',
                   help='with --on-fault resume: how long to wait for a restarted node or a '
                        'silent rig to come back, s (default 60)')
    s.add_argument('--max-restarts', type=int, default=3, metavar='N',
                   help='with --on-fault resume: restarts per node before giving up (default 3)')
    s.add_argument('--startup-timeout', type=float, default=30.0, metavar='S',
                   help='how long to wait for the nodes and the recorder (default 30)')
    return p


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    return build_parser().parse_args(argv)


def main(argv: list[str] | None = None, result: dict | None = None) -> int:
    """``experiment``: run, and return the exit status (a third Ctrl-C gives up at once)."""
    ns = parse_args(argv)
    with StopRequest(raise_after=2) as stop:
        try:
            return run(ns, stop=lambda: bool(stop), result=result)
        except UsageError as exc:
            print(f'experiment: {exc}', file=sys.stderr)
            return EXIT_USAGE


if __name__ == '__main__':
    sys.exit(main())
