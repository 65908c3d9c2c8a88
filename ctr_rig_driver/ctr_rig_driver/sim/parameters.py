"""The simulated rig's parameters, described once: :data:`PLANT_PARAMETERS`.

The rig driver declares each as ``plant.<name>`` from these specs, ``experiment
--plant-param`` checks against them, and :class:`PlantParameters` is the checked set the
plant is built from. SI units: rad, m, s.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from ctr_model.mechanics import DEFAULT_TRANSLATION_LIMITS, MODELS
from ctr_msgs_py.parameters import ConfigError, ParameterSpec

from ..rig import DEGREE
from .hysteresis import HYSTERESIS_MODELS

__all__ = ['PLANT_PARAMETERS', 'PlantParameters', 'MIN_FRICTION_NOISE', 'plant_overrides']

# Smallest non-zero friction_noise: the stick-slip element walks the twist path one slip at
# a time (at least friction_noise / 2 each), so tinier thresholds would cost millions of
# slips per turn while changing a 1 degree reading by nothing.
MIN_FRICTION_NOISE = 1e-4

PLANT_PARAMETERS: dict[str, ParameterSpec] = {
    'rotation_rate': ParameterSpec(
        2.0, 'speed of the indexer (inner tube rotation); 2 rad/s: a 1 degree step takes 8.7 ms',
        'rad/s', (1e-3, 1000.0)),
    'indexer_resolution': ParameterSpec(
        DEGREE, "step of the indexer's scale (0: reads exactly)", 'rad', (0.0, math.pi / 2)),
    'translation_rate': ParameterSpec(0.005, 'speed of the ball screw', 'm/s', (1e-6, 1.0)),
    'translation_resolution': ParameterSpec(
        1e-5, "step of the ball screw's scale (0: reads exactly)", 'm', (0.0, 0.01)),
    'disk_resolution': ParameterSpec(
        DEGREE, 'step of the graduated distal disk (0: reads exactly)', 'rad', (0.0, math.pi / 2)),
    'hysteresis_model': ParameterSpec(
        'prandtl_ishlinskii', 'mechanism of the hysteresis of the twist: prandtl_ishlinskii '
        '(NiTi hysteresis and friction of constant width) or moment_friction (Coulomb friction '
        'at the distal contact, proportional to the bending interaction moment there: widest '
        'where the tubes fight most)', one_of=HYSTERESIS_MODELS),
    'hysteresis_width': ParameterSpec(
        13.0 * DEGREE, 'forward/reverse difference of the saturated hysteresis loop of the '
        'twist (moment_friction: where the tubes fight most; 0: none); the default 13 deg '
        'measures 14 deg with the default noise and disk, as the paper measured', 'rad',
        (0.0, math.pi / 2)),
    'hysteresis_elements': ParameterSpec(
        8, 'play operators of the hysteresis (1: backlash with a parallelogram loop; more: '
        'thresholds spread evenly up to the largest, a loop with rounded corners)', '', (1, 1000)),
    'friction_noise': ParameterSpec(
        0.5 * DEGREE, 'largest stick-slip error of the twist (breakaway thresholds drawn '
        'uniformly from (friction_noise / 2, friction_noise]; 0: off)', 'rad', (0.0, 0.5),
        note=f'0 or at least {MIN_FRICTION_NOISE} rad'),
    'seed': ParameterSpec(0, 'seed of the stick-slip noise (same seed, same readings)', '',
                          (0, 2**31 - 1)),
    'shear_modulus_scale': ParameterSpec(
        1.0, "factor on both tubes' shear modulus in the rig's own (\"true\") tubes, so the rig "
        'can differ from the model', '', (0.1, 10.0)),
    'model': ParameterSpec('torsion', 'mechanics model of the true distal twist', one_of=MODELS),
    'joints': ParameterSpec(
        [], 'the joints the rig drives, by name (<tube>_rotation, <tube>_translation); a command '
        'for another joint is not applied (warned about once per joint, counted); empty: the '
        "innermost tube's rotation and translation (the paper's 2-DOF rig)", list_of=str),
}

_DEFAULT = {name: spec.default for name, spec in PLANT_PARAMETERS.items()}


@dataclass(frozen=True)
class PlantParameters:
    """The simulated rig's parameters (see PLANT_PARAMETERS for each), checked on
    construction, plus ``translation_limits`` (lower, upper) m: the ball screw's end stops,
    the tubes' translation limits (a two-tube file's), and ``gravity`` (x, y, z) m/s^2 on the
    weight of the tubes that have a density (the rig driver's ``gravity``, named as the
    model node's). Errors are ValueError ``name: reason``.
    """

    rotation_rate: float = _DEFAULT['rotation_rate']
    indexer_resolution: float = _DEFAULT['indexer_resolution']
    translation_rate: float = _DEFAULT['translation_rate']
    translation_resolution: float = _DEFAULT['translation_resolution']
    disk_resolution: float = _DEFAULT['disk_resolution']
    hysteresis_model: str = _DEFAULT['hysteresis_model']
    hysteresis_width: float = _DEFAULT['hysteresis_width']
    hysteresis_elements: int = _DEFAULT['hysteresis_elements']
    friction_noise: float = _DEFAULT['friction_noise']
    seed: int = _DEFAULT['seed']
    shear_modulus_scale: float = _DEFAULT['shear_modulus_scale']
    model: str = _DEFAULT['model']
    joints: tuple = ()
    translation_limits: tuple[float, float] = DEFAULT_TRANSLATION_LIMITS
    gravity: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        for name, spec in PLANT_PARAMETERS.items():
            object.__setattr__(self, name, spec.check(name, getattr(self, name)))
        joints = tuple(self.joints)
        if any(not j for j in joints):
            raise ConfigError('joints', 'empty joint name')
        twice = sorted({j for j in joints if joints.count(j) > 1})
        if twice:
            raise ConfigError('joints', f'{twice[0]!r} is named twice')
        object.__setattr__(self, 'joints', joints)
        gravity = ParameterSpec([0.0, 0.0, 0.0], '', 'm/s^2').check('gravity', list(self.gravity))
        if len(gravity) != 3:
            raise ConfigError('gravity', f'expected [x, y, z] in m/s^2, got {gravity!r}')
        object.__setattr__(self, 'gravity', tuple(g + 0.0 for g in gravity))
        if 0.0 < self.friction_noise < MIN_FRICTION_NOISE:
            raise ConfigError('friction_noise', f'must be 0 or at least {MIN_FRICTION_NOISE} '
                              f'rad, got {self.friction_noise}')
        limits = self.translation_limits
        if isinstance(limits, (str, bytes)) or not hasattr(limits, '__len__') or len(limits) != 2:
            raise ConfigError('translation_limits', f'expected [lower, upper], got {limits!r}')
        low, high = ParameterSpec([0.0, 0.0], '', 'm').check('translation_limits', list(limits))
        if low > high:
            raise ConfigError('translation_limits', f'lower {low} m is above upper {high} m')
        object.__setattr__(self, 'translation_limits', (low, high))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], strict: bool = True) -> 'PlantParameters':
        """Build from a mapping of parameter values (ints accepted for floats, lists for
        ``translation_limits``). Missing names keep their defaults; unknown names raise
        ValueError unless ``strict`` is False (then they are ignored, e.g. ``use_sim_time``).
        """
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown and strict:
            raise ConfigError(unknown[0], 'unknown plant parameter')
        return cls(**{k: v for k, v in values.items() if k in names})

    def as_dict(self) -> dict:
        """Parameter values (lists, not tuples)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        for name in ('translation_limits', 'joints', 'gravity'):
            out[name] = list(out[name])
        return out


def plant_overrides(items: list[str]) -> dict[str, Any]:
    """``['hysteresis_width=0', 'plant.seed=3']`` -> ``{'hysteresis_width': 0.0, 'seed': 3}``,
    checked against the plant's parameters (ValueError with one line: the runner's --plant-param).
    A list is comma-separated: ``joints=inner_rotation,inner_translation``, ``gravity=0,-9.81,0``.
    """
    out: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition('=')
        name = name.strip()
        if name.startswith('plant.'):
            name = name[len('plant.'):]
        if not sep or not name or not text.strip():
            raise ValueError(f'--plant-param: expected name=value, got {item!r}')
        if name not in PLANT_PARAMETERS:
            raise ValueError(f'--plant-param: unknown plant parameter {name!r} '
                             f'(known: {", ".join(sorted(PLANT_PARAMETERS))})')
        text = text.strip()
        kind = PLANT_PARAMETERS[name].kind
        try:
            if kind == 'str_list':
                out[name] = [t.strip() for t in text.split(',')]
            elif kind == 'float_list':
                out[name] = [float(t) for t in text.split(',')]
            else:
                out[name] = text if kind == 'str' else int(text) if kind == 'int' else float(text)
        except ValueError:
            raise ValueError(f'--plant-param {name}: not a valid value: {text!r}') from None
    try:
        PlantParameters.from_mapping(out)
    except ValueError as exc:
        raise ValueError(f'--plant-param {exc}') from None
    return out
