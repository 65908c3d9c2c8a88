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
from typing import Callable, Iterable

import numpy as np

from ctr_model.mechanics import solve
from ctr_model.params import load_tube_set

from ..rig import DEGREE
from .actuators import BallScrew, Disk, Indexer, finite
from .contact import DistalContact
from .hysteresis import MomentFriction, PrandtlIshlinskii, StickSlip
from .parameters import PlantParameters

__all__ = ['TwistModel', 'CoreTwistModel', 'PlantReading', 'CommandResult', 'RigPlant',
           'rig_tube_set', 'sweep_readings', 'up_down_sweep', 'loop_width']

#: ``twist_model(rotation_rad, translation_m) -> distal twist, rad``. It may keep state
#: (branch continuation); if it has a ``reset()`` method the plant calls it on reset.
TwistModel = Callable[[float, float], float]


def rig_tube_set(path: str | os.PathLike | None = None, shear_modulus_scale: float = 1.0,
                 translation_limits=None):
    """The tube set of a parameter file (default: the rig's, the paper's tubes #2 outer and
    #3 inner) with both shear moduli scaled and, if given, other translation limits (m).
    """
    tubes = load_tube_set(path)
    if translation_limits is not None:
        tubes = tubes.with_changes(translation_limits=tuple(translation_limits))
    return tubes.with_shear_modulus_scale(shear_modulus_scale)


class CoreTwistModel:
    """The true distal twist from the mechanics core (``ctr_model.mechanics.solve``),
    following the branch it is on from call to call (``previous=``).
    """

    def __init__(self, tubes, model: str = 'torsion'):
        self.tubes = tubes
        self.model = model
        self._previous = None

    def __call__(self, rotation: float, translation: float) -> float:
        solution = solve(self.tubes, rotation=rotation, translation=translation, samples=0,
                         model=self.model, previous=self._previous)
        self._previous = solution
        return float(solution.distal_twist)

    def reset(self) -> None:
        self._previous = None


@dataclass(frozen=True)
class PlantReading:
    """One sample of the rig. Angles rad, lengths m, velocities rad/s and m/s, time s.

    ``*_reading`` and ``disk_reading`` are what the scales show (quantized);
    ``true_twist`` and ``rotation``/``translation`` are ground truth for tests and logs.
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

    @property
    def moving(self) -> bool:
        return self.rotation_moving or self.translation_moving

    @property
    def at_stop(self) -> bool:
        return self.at_lower_stop or self.at_upper_stop


@dataclass(frozen=True)
class CommandResult:
    """What :meth:`RigPlant.command` did: targets now in force (rad, m) and what was clamped."""

    rotation_target: float
    translation_target: float
    translation_requested: float | None = None

    @property
    def translation_clamped(self) -> bool:
        requested = self.translation_requested
        return requested is not None and requested != self.translation_target

    @property
    def clamped(self) -> tuple[str, ...]:
        """Names of the axes whose command was cut at an end stop (empty: none)."""
        return ('translation',) if self.translation_clamped else ()


class RigPlant:
    """The simulated rig: indexer and ball screw in, graduated disk out.

    ``twist_model(rotation, translation) -> twist`` gives the true distal twist (rad). By
    default it is the mechanics core (model ``parameters.model``) on the rig's own "true"
    tubes: ``tubes`` (default: the rig's parameter file, :func:`rig_tube_set`) with the
    plant's translation limits and ``parameters.shear_modulus_scale`` applied. Moment
    friction (``parameters.hysteresis_model``) acts at the distal contact of those true
    tubes. Starts at rotation 0 and the translation in range closest to 0, with relaxed
    hysteresis. ValueError ``name: reason`` for a hysteresis these tubes cannot have.
    """

    def __init__(self, parameters: PlantParameters | None = None,
                 twist_model: TwistModel | None = None, tubes=None):
        self.parameters = p = parameters if parameters is not None else PlantParameters()
        tubes = rig_tube_set() if tubes is None else tubes
        true_tubes = tubes.with_changes(translation_limits=p.translation_limits) \
            .with_shear_modulus_scale(p.shear_modulus_scale)
        if twist_model is None:
            twist_model = CoreTwistModel(true_tubes, p.model)
        self.twist_model = twist_model
        self.indexer = Indexer(p.rotation_rate, p.indexer_resolution)
        self.screw = BallScrew(p.translation_rate, p.translation_resolution, p.translation_limits)
        self.contact = None
        if p.hysteresis_model == 'moment_friction':
            self.contact = DistalContact(true_tubes)
            self.hysteresis = MomentFriction(p.hysteresis_width, p.hysteresis_elements,
                                             self._friction_shape)
        else:
            self.hysteresis = PrandtlIshlinskii(p.hysteresis_width, p.hysteresis_elements)
        self.friction = StickSlip(p.friction_noise, p.seed)
        self.disk = Disk(p.disk_resolution)
        self.reset()

    def reset(self, rotation: float = 0.0, translation: float | None = None) -> None:
        """Place the actuators (rad, m; translation defaults to the one closest to 0), relax
        the hysteresis, restart the noise from its seed and the clock from 0.
        """
        low, high = self.parameters.translation_limits
        translation = min(max(0.0 if translation is None else finite('translation', translation),
                              low), high)
        self.indexer.place(finite('rotation', rotation))
        self.screw.place(translation)
        reset = getattr(self.twist_model, 'reset', None)
        if callable(reset):
            reset()
        self.time = 0.0
        self.true_twist = float(self.twist_model(self.indexer.position, self.screw.position))
        if self.contact is not None:
            self._friction_shape(self.true_twist, self.screw.position)  # refuse a bad width now
        self.hysteresis.reset(self.true_twist, self.screw.position)
        self.friction.reset(self.true_twist)

    def _friction_shape(self, twist: float, translation: float) -> float:
        """The moment-friction shape at the contact; refuses a width too wide for it."""
        value = self.contact.shape(twist, translation)
        self.hysteresis.check_slope(self.contact.steepest)
        return value

    def command(self, rotation: float | None = None, translation: float | None = None) -> CommandResult:
        """Set new targets (rad, m); None keeps an axis's target. A translation past an end
        stop drives to the stop and is reported in the result's ``clamped``.
        """
        if rotation is not None:
            self.indexer.command(rotation)
        requested = None
        if translation is not None:
            requested = finite('translation', translation)
            self.screw.command(requested)
        return CommandResult(self.indexer.target, self.screw.target, requested)

    def step(self, dt: float) -> PlantReading:
        """Advance ``dt`` s: actuators at their rates, then, if either moved, the true twist,
        hysteresis and friction along the path. Returns the new reading.
        """
        dt = finite('dt', dt)
        if dt < 0.0:
            raise ValueError(f'dt: must not be negative, got {dt}')
        before = (self.indexer.position, self.screw.position)
        self.indexer.step(dt)
        self.screw.step(dt)
        self.time += dt
        if (self.indexer.position, self.screw.position) != before:
            self.true_twist = float(self.twist_model(self.indexer.position, self.screw.position))
            self.friction.update(self.hysteresis.update(self.true_twist, self.screw.position))
        return self.reading()

    @property
    def settled(self) -> bool:
        """Both actuators are at their targets (the disk then no longer changes)."""
        return self.indexer.settled and self.screw.settled

    def reading(self) -> PlantReading:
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

