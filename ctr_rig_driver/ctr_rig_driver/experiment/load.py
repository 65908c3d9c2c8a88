"""What a run is loaded with and which joints it needs: the options' checks, before anything
is started or sent.

* :class:`TipLoad`: a dead tip load (``--tip-mass KG --gravity GX GY GZ`` or ``--tip-wrench
  FX FY FZ MX MY MZ``) and the gravity on the tubes' own weight (``--gravity``), from the
  command line, checked as the nodes check a wrench (``ctr_msgs_py.validate.tip_wrench``,
  against the limits the configuration gives them). Gravity has no default direction (it
  depends on how the rig is mounted): a mass without ``--gravity`` is refused.
* :data:`PROTOCOL_JOINTS` and :func:`check_driven`: the joints a protocol commands (the
  contract's inner_rotation and inner_translation: the protocol sets the translation, then
  sweeps the rotation) and the refusal of a rig that does not drive them all, so a recorded
  run never has model and rig disagree about the joints.

Pure Python apart from the contract's names (no node is created here).
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass
import math
from pathlib import Path

from ctr_model.mechanics import TubeError
from ctr_model.params import load_tube_set
from ctr_msgs_py import contract, validate
from ctr_msgs_py.param_file import ParameterFileError, load_parameters
from ctr_msgs_py.parameters import ConfigError

from ..sim.plant import driven_joints
from .errors import UsageError

__all__ = ['TipLoad', 'load_from_options', 'PROTOCOL_JOINTS', 'check_driven', 'simulated_rig_joints']


@dataclass(frozen=True)
class TipLoad:
    """A run's load: ``wrench`` (fx, fy, fz, mx, my, mz; N and N m, base frame: the force at
    the tip point and the moment about it), ``gravity`` (gx, gy, gz, m/s^2; None: not given)
    and the ``mass`` (kg) it came from, if it did.
    """

    wrench: tuple = (0.0,) * 6
    gravity: tuple | None = None
    mass: float | None = None

    @property
    def has_wrench(self) -> bool:
        return any(self.wrench)

    def describe(self) -> str:
        """One line for the terminal."""
        force = ', '.join(f'{v:.6g}' for v in self.wrench[:3])
        moment = ', '.join(f'{v:.6g}' for v in self.wrench[3:])
        parts = []
        if self.mass is not None:
            parts.append(f'a {self.mass * 1e3:g} g mass on the tip')
        parts.append(f'tip wrench F = ({force}) N, M = ({moment}) N m in {contract.DEFAULT_FRAME_ID}')
        if self.gravity is not None:
            parts.append(f'gravity ({", ".join(f"{g:g}" for g in self.gravity)}) m/s^2 on the tubes '
                         'that have a density')
        return '; '.join(parts)

    def as_record(self) -> dict:
        """What experiment.json holds."""
        return {'tip_mass_kg': self.mass, 'gravity': None if self.gravity is None else list(self.gravity),
                'tip_wrench': list(self.wrench), 'frame_id': contract.DEFAULT_FRAME_ID}


def _finite(option: str, values) -> tuple:
    out = tuple(float(v) for v in values)
    bad = [v for v in out if not math.isfinite(v)]
    if bad:
        raise UsageError(f'{option}: every value must be finite, got {bad[0]}')
    return tuple(v + 0.0 for v in out)


def _limits(config: Path | None, model_config: Path | None) -> tuple[float, float]:
    """The smallest max_tip_force (N) and max_tip_moment (N m) the nodes are configured with."""
    force, moment = validate.DEFAULT_MAX_TIP_FORCE, validate.DEFAULT_MAX_TIP_MOMENT
    for path, node in ((config, contract.RIG_NODE), (model_config or config, contract.MODEL_NODE)):
        if path is None:
            continue
        try:
            values = load_parameters(path, node)
        except ParameterFileError:
            continue     # the node will say what is wrong with its file
        for name, limit in (('max_tip_force', force), ('max_tip_moment', moment)):
            value = values.get(name)
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                if name == 'max_tip_force':
                    force = min(limit, float(value))
                else:
                    moment = min(limit, float(value))
    return force, moment


def load_from_options(ns: argparse.Namespace, config: Path | None = None,
                      model_config: Path | None = None) -> TipLoad | None:
    """The run's load from ``--tip-mass``, ``--tip-wrench`` and ``--gravity``, or None
    without any; UsageError (one line) for what cannot be.
    """
    mass, wrench, gravity = ns.tip_mass, ns.tip_wrench, ns.gravity
    if mass is None and wrench is None and gravity is None:
        return None
    if mass is not None and wrench is not None:
        raise UsageError('--tip-mass, --tip-wrench: give one (a mass hangs the wrench of its weight)')
    gravity = None if gravity is None else _finite('--gravity', gravity)
    if mass is not None:
        (mass,) = _finite('--tip-mass', [mass])
        if mass <= 0.0:
            raise UsageError(f'--tip-mass: must be above 0 kg, got {mass:g}')
        if gravity is None:
            raise UsageError('--tip-mass: gravity has no default direction (it depends on how the '
                             'rig is mounted): give --gravity GX GY GZ in m/s^2, base frame, e.g. '
                             '--gravity 0 -9.81 0')
        values = tuple(mass * g + 0.0 for g in gravity) + (0.0, 0.0, 0.0)
        option = '--tip-mass'
    elif wrench is not None:
        values = _finite('--tip-wrench', wrench)
        option = '--tip-wrench'
    else:
        values = (0.0,) * 6
        option = '--gravity'
    max_force, max_moment = _limits(config, model_config)
    try:
        checked = validate.tip_wrench('', values[:3], values[3:], max_force=max_force,
                                      max_moment=max_moment)
    except validate.CommandRejected as exc:
        raise UsageError(f'{option}: {exc.reason}') from None
    return TipLoad(checked.values, gravity, mass)


PROTOCOL_JOINTS = (contract.INNER_ROTATION, contract.INNER_TRANSLATION)
"""The joints a protocol commands: the inner tube's rotation (on its own topic or on
/ctr/joint_commands) and its translation (set before the sweep)."""


def check_driven(driven, where: str, needed=PROTOCOL_JOINTS) -> None:
    """UsageError (one line) when the rig does not drive every joint of ``needed``."""
    missing = [j for j in needed if j not in driven]
    if missing:
        raise UsageError(f'the protocol commands {" and ".join(needed)}, but the rig drives '
                         f'{", ".join(driven) or "no joint"} ({where}): refused before anything is '
                         f'sent (model and rig would disagree about {" and ".join(missing)})')


def simulated_rig_joints(config: Path, overrides: dict) -> tuple[str, ...]:
    """The joints the simulated rig would drive with ``config`` (its tubes and its
    ``plant.joints``) and the ``--plant-param`` ``overrides``; UsageError for joints the
    tubes lack.
    """
    try:
        tubes = load_tube_set(config)
        joints = overrides.get('joints')
        if joints is None:
            joints = load_parameters(config, contract.RIG_NODE).get('plant.joints') or ()
        return driven_joints(tubes, tuple(joints))
    except ConfigError as exc:
        where = '--plant-param' if 'joints' in overrides else '--config'
        raise UsageError(f'{where} plant.{exc}') from None
    except (TubeError, ParameterFileError) as exc:
        raise UsageError(f'--config: {exc}') from None
