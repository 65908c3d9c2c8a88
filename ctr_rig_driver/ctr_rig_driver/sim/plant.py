"""The simulated rig put together: indexer and ball screw in, graduated disk out.

Signal chain of the disk reading (docs/model.md §9), each stage a small class with state:

    rotation command -> Indexer (rate limit, 1 degree scale) --+
                                                               +-> twist model (true distal twist)
    translation command -> BallScrew (rate limit, end stops) --+        |
                                                                        v
       PrandtlIshlinskii (NiTi hysteresis, inter-tube friction) or MomentFriction
       (Coulomb friction at the distal contact, width following the interaction moment)
                                                                        v
                             StickSlip (seeded friction noise) -> Disk (1 degree scale)

Angles are not wrapped: the disk reading counts whole turns (a 0 -> 360 degree sweep reads
0 -> 360 degrees, not back to 0), as the twist model's output does. No ROS.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Callable, Iterable, Mapping, Sequence

import numpy as np

from ctr_model.mechanics import TubeSet
from ctr_model.params import load_tube_set
from ctr_msgs_py.parameters import ConfigError

from ..elastic import (ROTATION, Load, innermost_joints, joint_names, solve_at, translation_limits,
                       with_shear_modulus_scale)
from ..rig import DEGREE
from .actuators import BallScrew, Disk, Indexer, finite
from .contact import DistalContact
from .hysteresis import MomentFriction, PrandtlIshlinskii, StickSlip
from .parameters import PlantParameters

__all__ = ['TwistModel', 'CoreTwistModel', 'PlantReading', 'CommandResult', 'RigPlant',
           'rig_tube_set', 'driven_joints', 'sweep_readings', 'up_down_sweep', 'loop_width']

#: ``twist_model(rotation_rad, translation_m) -> distal twist, rad`` of the innermost tube's
#: joints (a stand-in for tests: no load, no other joints). It may keep state (branch
#: continuation); if it has a ``reset()`` method the plant calls it on reset. A twist model
#: with a ``twist(values, load)`` method (:class:`CoreTwistModel`) is given every joint's
#: value and the load instead.
TwistModel = Callable[[float, float], float]


def rig_tube_set(path: str | os.PathLike | None = None, shear_modulus_scale: float = 1.0,
                 translation_limits=None):
    """The tubes of a parameter file (default: the rig's, the paper's tubes #2 outer and #3
    inner: a TubeSet; an N-tube file: a TubeStack) with every shear modulus scaled and, for
    a TubeSet, if given, other translation limits (m).
    """
    tubes = load_tube_set(path)
    if translation_limits is not None and isinstance(tubes, TubeSet):
        tubes = tubes.with_changes(translation_limits=tuple(translation_limits))
    return with_shear_modulus_scale(tubes, shear_modulus_scale)


def driven_joints(tubes, joints: Sequence[str] = ()) -> tuple[str, ...]:
    """The joints a rig of ``tubes`` drives, in the tubes' joint order: ``joints`` (the
    ``plant.joints`` parameter), or for none the innermost tube's rotation and translation.
    ConfigError ``joints: reason`` for a joint these tubes do not have.
    """
    known = joint_names(tubes)
    if not joints:
        return innermost_joints(tubes)
    for name in joints:
        if name not in known:
            raise ConfigError('joints', f'{name!r} is not a joint of these tubes (they have '
                                        f'{", ".join(known)})')
    return tuple(j for j in known if j in joints)


class CoreTwistModel:
    """The true distal twist from the mechanics core (``ctr_model.mechanics.solve``) at
    every joint's value under the load, following the branch it is on from call to call
    (``previous=``).
    """

    def __init__(self, tubes, model: str = 'torsion'):
        self.tubes = tubes
        self.model = model
        self._previous = None

    def twist(self, values: Mapping[str, float], load: Load) -> float:
        """The distal twist (rad) at joint ``values`` ({joint: value}) under ``load``."""
        solution = solve_at(self.tubes, values, load, model=self.model, previous=self._previous)
        self._previous = solution
        return float(solution.distal_twist)

    def __call__(self, rotation: float, translation: float) -> float:
        """Unloaded, at the innermost tube's joints (every other joint at 0)."""
        rotation_joint, translation_joint = innermost_joints(self.tubes)
        return self.twist({rotation_joint: rotation, translation_joint: translation}, Load())

    def reset(self) -> None:
        self._previous = None


@dataclass(frozen=True)
class PlantReading:
    """One sample of the rig. Angles rad, lengths m, velocities rad/s and m/s, time s.

    ``*_reading`` and ``disk_reading`` are what the scales show (quantized);
    ``true_twist`` and ``rotation``/``translation`` are ground truth for tests and logs.
    ``rotation*`` and ``translation*`` are the innermost tube's joints (the disk's input);
    ``joints``, ``joint_readings`` and ``joint_velocities`` every joint the rig drives.
    """

    time: float
    rotation_reading: float
    translation_reading: float
    rotation_velocity: float
    translation_velocity: float
    disk_reading: float
    true_twist: float
    rotation: float
    translation: float
    rotation_target: float
    translation_target: float
    rotation_moving: bool
    translation_moving: bool
    at_lower_stop: bool
    at_upper_stop: bool
    joints: tuple = ()
    joint_readings: tuple = ()
    joint_velocities: tuple = ()

    @property
    def moving(self) -> bool:
        return self.rotation_moving or self.translation_moving

    @property
    def at_stop(self) -> bool:
        return self.at_lower_stop or self.at_upper_stop


@dataclass(frozen=True)
class CommandResult:
    """What :meth:`RigPlant.command` did: the innermost tube's targets now in force (rad, m),
    every translation cut at an end stop (``clamps``: (joint, requested, target) m) and the
    joints named that the rig does not drive (``undriven``: not applied).
    """

    rotation_target: float
    translation_target: float
    translation_requested: float | None = None
    clamps: tuple = ()
    undriven: tuple = ()

    @property
    def translation_clamped(self) -> bool:
        """The innermost tube's translation was cut at a stop."""
        requested = self.translation_requested
        return requested is not None and requested != self.translation_target

    @property
    def clamped(self) -> tuple[str, ...]:
        """The axes whose command was cut at an end stop: 'translation' for the innermost
        tube's (listed first in ``clamps``), another tube's by its joint name (empty: none).
        """
        names = [j for j, _, _ in self.clamps]
        if self.translation_clamped:
            names[0] = 'translation'
        return tuple(names)


class RigPlant:
    """The simulated rig: indexers and ball screws in, graduated disk out.

    ``twist_model`` gives the true distal twist (rad). By default it is the mechanics core
    (model ``parameters.model``) on the rig's own "true" tubes: ``tubes`` (default: the
    rig's parameter file, :func:`rig_tube_set`; a TubeSet or, for N tubes, a TubeStack) with
    the plant's translation limits (a TubeSet) and ``parameters.shear_modulus_scale``
    applied, under the tip load (:meth:`apply_wrench`) and ``parameters.gravity`` on the
    tubes that have a density. The rig drives ``parameters.joints`` (default the innermost
    tube's rotation and translation): an indexer for each rotation, a ball screw for each
    translation; every other joint stays where it starts. Each joint starts at ``initial``
    ({joint: value}, default 0; a translation clamped into its limits), with relaxed
    hysteresis. Moment friction (``parameters.hysteresis_model``) acts at the distal
    contact of two true tubes. ConfigError ``name: reason`` for joints or a hysteresis these
    tubes cannot have.
    """

    def __init__(self, parameters: PlantParameters | None = None,
                 twist_model: TwistModel | None = None, tubes=None,
                 initial: Mapping[str, float] | None = None):
        self.parameters = p = parameters if parameters is not None else PlantParameters()
        tubes = rig_tube_set() if tubes is None else tubes
        if isinstance(tubes, TubeSet):
            tubes = tubes.with_changes(translation_limits=p.translation_limits)
        true_tubes = with_shear_modulus_scale(tubes, p.shear_modulus_scale)
        self.tubes = true_tubes
        self.joint_names = joint_names(true_tubes)
        self.driven = driven_joints(true_tubes, p.joints)
        self.rotation_joint, self.translation_joint = innermost_joints(true_tubes)
        unknown = sorted(set(initial or {}) - set(self.joint_names))
        if unknown:
            raise ConfigError(f'initial.{unknown[0]}', 'not a joint of these tubes')
        self.initial = {j: finite(f'initial.{j}', (initial or {}).get(j, 0.0)) for j in self.joint_names}
        if twist_model is None:
            twist_model = CoreTwistModel(true_tubes, p.model)
        self.twist_model = twist_model
        limits = translation_limits(true_tubes)
        self.axes: dict[str, Indexer | BallScrew] = {}
        for joint in self.joint_names:
            if joint.endswith(ROTATION):
                self.axes[joint] = Indexer(p.rotation_rate, p.indexer_resolution)
            else:
                self.axes[joint] = BallScrew(p.translation_rate, p.translation_resolution, limits[joint])
        self.indexer = self.axes[self.rotation_joint]
        self.screw = self.axes[self.translation_joint]
        self.load = Load(gravity=p.gravity)
        self._load_changed = False
        self.contact = None
        if p.hysteresis_model == 'moment_friction':
            pair = true_tubes if isinstance(true_tubes, TubeSet) else true_tubes.two_tube_set()
            if pair is None:
                raise ConfigError('hysteresis_model', 'moment_friction acts at the distal contact '
                                  f'of two tubes; these are {len(self.joint_names) // 2} '
                                  '(use prandtl_ishlinskii)')
            self.contact = DistalContact(pair)
            self.hysteresis = MomentFriction(p.hysteresis_width, p.hysteresis_elements,
                                             self._friction_shape)
        else:
            self.hysteresis = PrandtlIshlinskii(p.hysteresis_width, p.hysteresis_elements)
        self.friction = StickSlip(p.friction_noise, p.seed)
        self.disk = Disk(p.disk_resolution)
        self.reset()

    # -- state

    def positions(self) -> dict[str, float]:
        """Every joint's position now (rad, m)."""
        return {joint: axis.position for joint, axis in self.axes.items()}

    def _true(self) -> float:
        model = self.twist_model
        if hasattr(model, 'twist'):
            return float(model.twist(self.positions(), self.load))
        if not self.load.zero:
            raise ValueError('tip wrench: this twist model takes no load')
        return float(model(self.indexer.position, self.screw.position))

    def reset(self, rotation: float | None = None, translation: float | None = None,
              positions: Mapping[str, float] | None = None) -> None:
        """Place the actuators: every joint at its initial value, then ``positions`` ({joint:
        value}), and where the rig drives them the innermost tube's rotation at ``rotation``
        (rad) and translation at ``translation`` (m), if given (each translation clamped into
        its limits); relax the hysteresis, restart the noise from its seed and the clock from
        0. The load stays.
        """
        start = dict(self.initial)
        for joint, value in (positions or {}).items():
            if joint not in self.axes:
                raise ValueError(f'{joint}: not a joint of these tubes')
            start[joint] = finite(joint, value)
        if rotation is not None and self.rotation_joint in self.driven:
            start[self.rotation_joint] = finite('rotation', rotation)
        if translation is not None and self.translation_joint in self.driven:
            start[self.translation_joint] = finite('translation', translation)
        for joint, axis in self.axes.items():
            value = start[joint]
            if isinstance(axis, BallScrew):
                value = min(max(value, axis.limits[0]), axis.limits[1])
            axis.place(value)
        reset = getattr(self.twist_model, 'reset', None)
        if callable(reset):
            reset()
        self.time = 0.0
        self._load_changed = False
        self.true_twist = self._true()
        if self.contact is not None:
            self._friction_shape(self.true_twist, self.screw.position)  # refuse a bad width now
        self.hysteresis.reset(self.true_twist, self.screw.position)
        self.friction.reset(self.true_twist)

    def _friction_shape(self, twist: float, translation: float) -> float:
        """The moment-friction shape at the contact; refuses a width too wide for it."""
        value = self.contact.shape(twist, translation)
        self.hysteresis.check_slope(self.contact.steepest)
        return value

    def apply_wrench(self, wrench: Sequence[float]) -> bool:
        """Hang a dead tip load (fx, fy, fz, mx, my, mz: N and N m, base frame) on the true
        tubes from the next step on (the twist then moves under it through the hysteresis, as
        for a move of the joints); returns whether it differs from the one in force.
        """
        load = Load(wrench, self.load.gravity)
        if load == self.load:
            return False
        if not hasattr(self.twist_model, 'twist'):
            raise ValueError('tip wrench: this twist model takes no load')
        self.load = load
        self._load_changed = True
        return True

    @property
    def wrench(self) -> tuple:
        return self.load.wrench

    # -- commands

    def command(self, rotation: float | None = None, translation: float | None = None) -> CommandResult:
        """Set the innermost tube's targets (rad, m); None keeps an axis's target. A
        translation past an end stop drives to the stop and is reported in ``clamped``.
        """
        values = {}
        if rotation is not None:
            values[self.rotation_joint] = rotation
        if translation is not None:
            values[self.translation_joint] = translation
        return self.command_joints(values)

    def command_joints(self, values: Mapping[str, float]) -> CommandResult:
        """Set the targets of the joints named ({joint: rad or m}): those the rig drives are
        applied (a translation past an end stop drives to the stop: ``clamps``), the others
        listed in ``undriven`` and not applied. ValueError for a joint these tubes lack.
        """
        clamps, undriven = [], []
        requested = None
        for joint in values:
            if joint not in self.axes:
                raise ValueError(f'{joint}: not a joint of these tubes')
        self._check_targets(values)
        for joint, value in values.items():
            if joint not in self.driven:
                undriven.append(joint)
                continue
            axis = self.axes[joint]
            if isinstance(axis, BallScrew):
                value = finite(joint if joint != self.translation_joint else 'translation', value)
                target, cut = axis.command(value)
                if joint == self.translation_joint:
                    requested = value
                if cut:
                    clamps.append((joint, value, target))
            else:
                axis.command(value)
        clamps.sort(key=lambda c: c[0] != self.translation_joint)
        return CommandResult(self.indexer.target, self.screw.target, requested, tuple(clamps),
                             tuple(undriven))

    def _check_targets(self, values: Mapping[str, float]) -> None:
        """N tubes: the translation targets ``values`` would leave (each clamped at its stops)
        must keep the constraints between tube ends (the path there keeps them too: they are
        linear in the translations); TubeError naming the joint otherwise.
        """
        if isinstance(self.tubes, TubeSet):
            return
        targets = []
        for joint in self.joint_names:
            axis = self.axes[joint]
            if not isinstance(axis, BallScrew):
                continue
            target = axis.target
            if joint in values and joint in self.driven:
                value = finite(joint, values[joint])
                target = min(max(value, axis.limits[0]), axis.limits[1])
            targets.append(target)
        self.tubes.check_translations(targets)

    def step(self, dt: float) -> PlantReading:
        """Advance ``dt`` s: actuators at their rates, then, if one moved or the load changed,
        the true twist, hysteresis and friction along the path. Returns the new reading.
        """
        dt = finite('dt', dt)
        if dt < 0.0:
            raise ValueError(f'dt: must not be negative, got {dt}')
        before = [axis.position for axis in self.axes.values()]
        for joint in self.driven:
            self.axes[joint].step(dt)
        self.time += dt
        if self._load_changed or [axis.position for axis in self.axes.values()] != before:
            self._load_changed = False
            self.true_twist = self._true()
            self.friction.update(self.hysteresis.update(self.true_twist, self.screw.position))
        return self.reading()

    @property
    def settled(self) -> bool:
        """Every driven axis is at its target (the disk then no longer changes)."""
        return all(self.axes[j].settled for j in self.driven) and not self._load_changed

    def reading(self) -> PlantReading:
        driven = [self.axes[j] for j in self.driven]
        return PlantReading(
            time=self.time,
            rotation_reading=self.indexer.reading,
            translation_reading=self.screw.reading,
            rotation_velocity=self.indexer.velocity,
            translation_velocity=self.screw.velocity,
            disk_reading=self.disk.read(self.friction.output),
            true_twist=self.true_twist,
            rotation=self.indexer.position,
            translation=self.screw.position,
            rotation_target=self.indexer.target,
            translation_target=self.screw.target,
            rotation_moving=self.indexer.moving,
            translation_moving=self.screw.moving,
            at_lower_stop=self.screw.at_lower_stop,
            at_upper_stop=self.screw.at_upper_stop,
            joints=self.driven,
            joint_readings=tuple(a.reading for a in driven),
            joint_velocities=tuple(a.velocity for a in driven),
        )


def sweep_readings(plant: RigPlant, inputs_rad: Iterable[float], dwell_s: float = 0.0,
                   dt: float = 1e-3, translation: float | None = None) -> np.ndarray:
    """Command each input rotation (rad) in turn, step ``dt`` s until settled, wait
    ``dwell_s`` s, and record the disk reading (rad). Returns an array, one per input.
    """
    if dt <= 0.0:
        raise ValueError(f'dt: must be positive, got {dt}')
    readings = []
    for rotation in inputs_rad:
        plant.command(rotation=float(rotation), translation=translation)
        p = plant.parameters
        travel = max(abs(plant.indexer.target - plant.indexer.position) / p.rotation_rate,
                     abs(plant.screw.target - plant.screw.position) / p.translation_rate)
        budget = int(math.ceil(travel / dt)) + 2
        for _ in range(budget):
            if plant.settled:
                break
            plant.step(dt)
        if not plant.settled:
            raise RuntimeError(f'sweep_readings: not settled after {budget} steps of {dt} s')
        if dwell_s > 0.0:
            plant.step(dwell_s)  # nothing moves while settled, so one step is the whole dwell
        readings.append(plant.reading().disk_reading)
    return np.asarray(readings, dtype=float)


def up_down_sweep(full_scale: float = 2.0 * math.pi, step: float = DEGREE) -> np.ndarray:
    """Inputs 0 -> full_scale -> 0 (rad) in ``step`` increments, the turning point once."""
    n = int(round(full_scale / step))
    up = np.arange(n + 1) * step
    return np.concatenate([up, up[-2::-1]])


def loop_width(inputs_rad: Iterable[float], readings_rad: Iterable[float]) -> float:
    """Largest |forward - reverse| reading (rad) over the inputs the return leg shares with the
    forward leg of an up-then-down sweep (split at the largest input).
    """
    x = np.asarray(list(inputs_rad), dtype=float)
    y = np.asarray(list(readings_rad), dtype=float)
    turn = int(np.argmax(x))
    forward = np.interp(x[turn + 1:], x[:turn + 1], y[:turn + 1])
    return float(np.max(np.abs(forward - y[turn + 1:]))) if turn + 1 < len(x) else 0.0

