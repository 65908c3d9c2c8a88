"""The simulated test rig: a plain-Python stand-in for the hardware (MODEL.md section 5).

No rclpy here; a ROS node wraps :class:`RigPlant` later. SI units throughout: angles in
rad, lengths in m, time in s, rates in rad/s and m/s.

Signal chain of the disk reading, each stage a small class with explicit state:

    rotation command -> Indexer (rate limit, 1 degree scale) --+
                                                               +-> twist model (true distal twist)
    translation command -> BallScrew (rate limit, end stops) --+        |
                                                                        v
                     PrandtlIshlinskii (NiTi hysteresis, inter-tube friction)
                                                                        v
                             StickSlip (seeded friction noise) -> Disk (1 degree scale)

Hysteresis and noise are driven by the path of the twist only, never by time, so the same
input path read at any speed or step size gives the same readings.

Angles are not wrapped: the disk reading counts whole turns (a 0 -> 360 degree sweep reads
0 -> 360 degrees, not back to 0), as the twist model's output does.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import numpy as np

__all__ = [
    'TwistModel', 'PlantParameters', 'PlantReading', 'CommandResult', 'Indexer', 'BallScrew',
    'PrandtlIshlinskii', 'StickSlip', 'Disk', 'CoreTwistModel', 'RigPlant', 'quantize',
    'rig_tube_set', 'rig_config_path', 'scale_shear_modulus', 'sweep_readings', 'up_down_sweep', 'loop_width',
]

DEGREE = math.pi / 180.0

#: ``twist_model(rotation_rad, translation_m) -> distal twist, rad``. It may keep state
#: (branch continuation); if it has a ``reset()`` method the plant calls it on reset.
TwistModel = Callable[[float, float], float]

# Smallest non-zero friction_noise: the stick-slip element walks the twist path one slip at
# a time (at least friction_noise / 2 each), so tinier thresholds would cost millions of
# slips per turn while changing a 1 degree reading by nothing.
MIN_FRICTION_NOISE = 1e-4


def quantize(value: float, resolution: float) -> float:
    """``round(value / resolution) * resolution`` (half to even); 0 resolution reads exactly."""
    if resolution == 0.0:
        return float(value)
    return round(value / resolution) * resolution


# --------------------------------------------------------------------------- parameters

@dataclass(frozen=True)
class PlantParameters:
    """The simulated rig's parameters, SI units. Validated on construction.

    rotation_rate: rad/s, speed of the indexer (2 rad/s: a 1 degree step takes 8.7 ms).
    indexer_resolution: rad, step of the indexer's scale (0: reads exactly).
    translation_rate: m/s, speed of the ball screw.
    translation_limits: (lower, upper) m, the ball screw's end stops; the plant starts at
        the translation in the range closest to 0.
    translation_resolution: m, step of the ball screw's scale (0: reads exactly).
    disk_resolution: rad, step of the graduated disk (0: reads exactly).
    hysteresis_width: rad, the largest forward/reverse difference of the hysteresis operator
        alone once the loop is saturated (0: no hysteresis). The default, 13 degrees, makes
        the MEASURED loop of a 0 -> 360 -> 0 sweep in 1 degree steps the paper's 14 degrees:
        the default friction noise (stick-slip lags in the direction of travel) and the
        1 degree disk widen it by 1 degree.
    hysteresis_elements: number of play operators (1: a backlash with a parallelogram loop;
        more: thresholds spread evenly up to the largest, a loop with rounded corners).
    friction_noise: rad, largest stick-slip error (breakaway thresholds are drawn uniformly
        from (friction_noise / 2, friction_noise]); 0 turns stick-slip off.
    seed: seed of the stick-slip random generator (a non-negative int).
    shear_modulus_scale: factor on both tubes' shear modulus in the plant's own ("true")
        tubes, so the plant can differ from the model; used only by the default twist model
        built from the mechanics core.
    """

    rotation_rate: float = 2.0
    indexer_resolution: float = DEGREE
    translation_rate: float = 0.005
    translation_limits: tuple[float, float] = (-0.1, 0.1)
    translation_resolution: float = 1e-5
    disk_resolution: float = DEGREE
    hysteresis_width: float = 13.0 * DEGREE
    hysteresis_elements: int = 8
    friction_noise: float = 0.5 * DEGREE
    seed: int = 0
    shear_modulus_scale: float = 1.0

    def __post_init__(self):
        for f in fields(self):
            if f.name in ('hysteresis_elements', 'seed', 'translation_limits'):
                continue
            value = _number(f.name, getattr(self, f.name))
            object.__setattr__(self, f.name, value)
        for name in ('rotation_rate', 'translation_rate', 'shear_modulus_scale'):
            if getattr(self, name) <= 0.0:
                raise ValueError(f'{name}: must be positive, got {getattr(self, name)}')
        for name in ('indexer_resolution', 'translation_resolution', 'disk_resolution',
                     'hysteresis_width', 'friction_noise'):
            if getattr(self, name) < 0.0:
                raise ValueError(f'{name}: must not be negative, got {getattr(self, name)}')
        if 0.0 < self.friction_noise < MIN_FRICTION_NOISE:
            raise ValueError(f'friction_noise: must be 0 or at least {MIN_FRICTION_NOISE} rad, '
                             f'got {self.friction_noise}')
        for name in ('hysteresis_elements', 'seed'):
            value = getattr(self, name)
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise ValueError(f'{name}: expected an integer, got {value!r}')
            object.__setattr__(self, name, int(value))
        if self.hysteresis_elements < 1:
            raise ValueError(f'hysteresis_elements: must be at least 1, got {self.hysteresis_elements}')
        if self.seed < 0:
            raise ValueError(f'seed: must not be negative, got {self.seed}')
        limits = self.translation_limits
        if isinstance(limits, (str, bytes)) or not hasattr(limits, '__len__') or len(limits) != 2:
            raise ValueError(f'translation_limits: expected [lower, upper], got {limits!r}')
        low, high = (_number('translation_limits', v) for v in limits)
        if low > high:
            raise ValueError(f'translation_limits: lower {low} m is above upper {high} m')
        object.__setattr__(self, 'translation_limits', (low, high))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], strict: bool = True) -> 'PlantParameters':
        """Build from a mapping of ROS parameter values (ints accepted for floats, lists for
        ``translation_limits``). Missing names keep their defaults; unknown names raise
        ValueError unless ``strict`` is False (then they are ignored, e.g. a node's
        ``tubes.*`` or ``use_sim_time``)."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown and strict:
            raise ValueError(f'{unknown[0]}: unknown plant parameter')
        return cls(**{k: v for k, v in values.items() if k in names})

    def as_dict(self) -> dict:
        """ROS-parameter-friendly values (lists, not tuples)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out['translation_limits'] = list(self.translation_limits)
        return out


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f'{name}: expected a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f'{name}: must be finite, got {value}')
    return value


# --------------------------------------------------------------------------- actuators

class _RateLimitedAxis:
    """A position that moves toward its target at a constant speed and stops on it exactly."""

    def __init__(self, rate: float, resolution: float, position: float):
        self.rate = rate
        self.resolution = resolution
        self.position = float(position)
        self.target = float(position)
        self.velocity = 0.0

    @property
    def moving(self) -> bool:
        return self.position != self.target

    @property
    def settled(self) -> bool:
        return not self.moving

    @property
    def reading(self) -> float:
        """The scale's reading, quantized to ``resolution``."""
        return quantize(self.position, self.resolution)

    def step(self, dt: float) -> None:
        """Advance ``dt`` s; ``velocity`` becomes the mean speed over the step."""
        before = self.position
        remaining = self.target - self.position
        reach = self.rate * dt
        # Land on the target exactly so a settled axis matches its command bit for bit.
        self.position = self.target if abs(remaining) <= reach else before + math.copysign(reach, remaining)
        self.velocity = (self.position - before) / dt if dt > 0.0 else 0.0

    def place(self, position: float) -> None:
        self.position = self.target = float(position)
        self.velocity = 0.0


class Indexer(_RateLimitedAxis):
    """GN200 dividing head turning the inner tube's base: unlimited rotation, rad.

    ``rate``: rad/s; ``resolution``: rad step of its scale.
    """

    def __init__(self, rate: float = 2.0, resolution: float = DEGREE, position: float = 0.0):
        super().__init__(rate, resolution, position)

    def command(self, target: float) -> float:
        self.target = _number('rotation', target)
        return self.target


class BallScrew(_RateLimitedAxis):
    """Ball screw translating the inner tube, m, between end stops ``limits`` (m)."""

    def __init__(self, rate: float = 0.005, resolution: float = 1e-5,
                 limits: tuple[float, float] = (-0.1, 0.1), position: float = 0.0):
        self.limits = (float(limits[0]), float(limits[1]))
        super().__init__(rate, resolution, min(max(position, self.limits[0]), self.limits[1]))

    def command(self, target: float) -> tuple[float, bool]:
        """Set the target, clamped to the stops; returns (target used, whether clamped)."""
        requested = _number('translation', target)
        low, high = self.limits
        self.target = min(max(requested, low), high)
        return self.target, self.target != requested

    @property
    def at_lower_stop(self) -> bool:
        return self.position <= self.limits[0]

    @property
    def at_upper_stop(self) -> bool:
        return self.position >= self.limits[1]


# --------------------------------------------------------------------------- hysteresis and friction

class PrandtlIshlinskii:
    """Rate-independent hysteresis: the mean of ``elements`` play (backlash) operators.

    Thresholds r_i = r_max i / n (i = 1..n), equal weights 1/n. Going one way long enough,
    the output lags the input by the mean threshold r_max (n + 1) / (2 n); reversing, it
    sticks, then turns with a slope that grows as the plays engage, so the forward/reverse
    difference of a saturated loop is ``width`` = r_max (n + 1) / n. It is reached after
    2 r_max of travel past a reversal, which is why it is smallest near the ends of a sweep.
    Input and output in rad. Width 0 is the identity, exactly.
    """

    def __init__(self, width: float, elements: int = 8, initial: float = 0.0):
        if width < 0.0:
            raise ValueError(f'hysteresis_width: must not be negative, got {width}')
        n = int(elements)
        r_max = width * n / (n + 1)
        self.width = width
        self.thresholds = r_max * np.arange(1, n + 1) / n
        self.reset(initial)

    def reset(self, value: float) -> None:
        """Relaxed state: every play centred on ``value`` (rad)."""
        self._plays = np.full(self.thresholds.shape, float(value))
        self.input = float(value)
        self.output = float(value)

    def update(self, value: float) -> float:
        """Move the input to ``value`` (rad) along a monotone path; returns the output, rad.

        A play's state after a monotone path depends only on its end point, so calling this
        once per step, at any step size, gives the same result."""
        value = float(value)
        self._plays = np.clip(self._plays, value - self.thresholds, value + self.thresholds)
        # Written as input + mean offset so width 0 returns the input bit for bit.
        self.input = value
        self.output = value + float(np.mean(self._plays - value))
        return self.output


class StickSlip:
    """Seeded stick-slip friction noise on a twist path, rad.

    The output sticks while the input moves away from it; when the elastic error reaches the
    breakaway threshold b it slips past the input by ``OVERSHOOT`` * b (a damped slip: part
    of the released elastic energy carries it on), then a new b is drawn uniformly from
    (amplitude / 2, amplitude]. The error stays within [-amplitude, OVERSHOOT * amplitude]
    in the direction of travel, with a mean lag of about 0.2 amplitude.
    Slips are placed where the path crosses a threshold, not where a step happens to end,
    so the readings do not depend on the step size. Amplitude 0 passes the input through.
    """

    # Below 1/2 so a slip never lands past the next threshold (b > amplitude / 2): there is
    # no slip-back cascade and the two loops in update() see the events in path order.
    OVERSHOOT = 0.45

    def __init__(self, amplitude: float, seed: int = 0, initial: float = 0.0):
        if amplitude < 0.0:
            raise ValueError(f'friction_noise: must not be negative, got {amplitude}')
        self.amplitude = amplitude
        self.seed = seed
        self.reset(initial)

    def reset(self, value: float) -> None:
        """Restart the random generator from ``seed`` with the output resting at ``value``."""
        self._rng = np.random.default_rng(self.seed)
        self.output = float(value)
        self.slips = 0
        self._threshold = self._draw()

    def _draw(self) -> float:
        return self.amplitude * (1.0 - 0.5 * self._rng.random())  # (a/2, a]

    def update(self, value: float) -> float:
        """Move the input to ``value`` (rad) along a monotone path; returns the output, rad."""
        value = float(value)
        if self.amplitude == 0.0:
            self.output = value
            return value
        while value - self.output >= self._threshold:
            self.output += (1.0 + self.OVERSHOOT) * self._threshold
            self._threshold = self._draw()
            self.slips += 1
        while self.output - value >= self._threshold:
            self.output -= (1.0 + self.OVERSHOOT) * self._threshold
            self._threshold = self._draw()
            self.slips += 1
        return self.output


class Disk:
    """The graduated disk on the outer tube: reads the pointer angle on ``resolution`` (rad) steps."""

    def __init__(self, resolution: float = DEGREE):
        self.resolution = resolution

    def read(self, angle: float) -> float:
        return quantize(angle, self.resolution)


# --------------------------------------------------------------------------- the twist model

def rig_config_path() -> Path:
    """The rig's parameter file: ``config/rig.yaml`` of the working tree when this module runs
    from it, else the installed ``share/ctr_model/config/rig.yaml`` (ament index)."""
    here = Path(__file__).resolve()
    source = here.parents[2] / 'config' / 'rig.yaml'
    if source.is_file():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory('ctr_model')) / 'config' / 'rig.yaml'
    except Exception as err:  # PackageNotFoundError, or no AMENT_PREFIX_PATH
        raise RuntimeError(f'rig.yaml: not found next to the sources ({source}) nor in the '
                           f'ctr_model share folder ({err})') from None


def scale_shear_modulus(tubes, shear_modulus_scale: float):
    """``tubes`` (a TubeSet) with both tubes' shear modulus multiplied by the scale."""
    if shear_modulus_scale == 1.0:
        return tubes
    return tubes.with_changes(
        outer={'shear_modulus': tubes.outer.shear_modulus * shear_modulus_scale},
        inner={'shear_modulus': tubes.inner.shear_modulus * shear_modulus_scale})


def rig_tube_set(path: str | os.PathLike | None = None, shear_modulus_scale: float = 1.0,
                 translation_limits=None):
    """The tube set of a parameter file (default :func:`rig_config_path`, the paper's rig:
    tube #2 outer, #3 inner, Table II) with both shear moduli scaled and, if given, other
    translation limits (m). Needs ``ctr_model``."""
    from ctr_model.params import load_tube_set

    tubes = load_tube_set(rig_config_path() if path is None else path)
    if translation_limits is not None:
        tubes = tubes.with_changes(translation_limits=tuple(translation_limits))
    return scale_shear_modulus(tubes, shear_modulus_scale)


class CoreTwistModel:
    """The true distal twist from the mechanics core (``ctr_model.mechanics.solve``),
    following the branch it is on from call to call (``previous=``)."""

    def __init__(self, tubes, model: str = 'torsion'):
        try:
            from ctr_model.mechanics import solve
        except ImportError as err:
            raise RuntimeError(f'twist_model: the mechanics core is not importable ({err}); '
                               f'pass twist_model=') from err
        self._solve = solve
        self.tubes = tubes
        self.model = model
        self._previous = None

    def __call__(self, rotation: float, translation: float) -> float:
        solution = self._solve(self.tubes, rotation=rotation, translation=translation, samples=0,
                               model=self.model, previous=self._previous)
        self._previous = solution
        return float(solution.distal_twist)

    def reset(self) -> None:
        self._previous = None


# --------------------------------------------------------------------------- the rig

@dataclass(frozen=True)
class PlantReading:
    """One sample of the rig. Angles rad, lengths m, velocities rad/s and m/s, time s.

    ``*_reading`` and ``disk_reading`` are what the scales show (quantized);
    ``true_twist`` and ``rotation``/``translation`` are ground truth for tests and logs."""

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
        return self.translation_requested is not None and self.translation_requested != self.translation_target

    @property
    def clamped(self) -> tuple[str, ...]:
        """Names of the axes whose command was cut at an end stop (empty: none)."""
        return ('translation',) if self.translation_clamped else ()


class RigPlant:
    """The simulated rig: indexer and ball screw in, graduated disk out.

    ``twist_model(rotation, translation) -> twist`` gives the true distal twist (rad); by
    default it is built from the mechanics core on the tubes of ``config/rig.yaml``
    (:func:`rig_tube_set`) with ``parameters.shear_modulus_scale`` and the plant's translation
    limits; ``tubes=`` replaces that tube set (used as given: apply the scale with
    :func:`scale_shear_modulus`). Starts at rotation
    0 and the translation in range closest to 0, with relaxed hysteresis.
    """

    def __init__(self, parameters: PlantParameters | None = None,
                 twist_model: TwistModel | None = None, tubes=None):
        self.parameters = p = parameters if parameters is not None else PlantParameters()
        if twist_model is None:
            if tubes is None:
                try:
                    tubes = rig_tube_set(None, p.shear_modulus_scale, p.translation_limits)
                except ImportError as err:
                    raise RuntimeError(f'twist_model: the mechanics core is not importable '
                                       f'({err}); pass twist_model=') from err
            twist_model = CoreTwistModel(tubes)
        self.twist_model = twist_model
        self.indexer = Indexer(p.rotation_rate, p.indexer_resolution)
        self.screw = BallScrew(p.translation_rate, p.translation_resolution, p.translation_limits)
        self.hysteresis = PrandtlIshlinskii(p.hysteresis_width, p.hysteresis_elements)
        self.friction = StickSlip(p.friction_noise, p.seed)
        self.disk = Disk(p.disk_resolution)
        self.reset()

    def reset(self, rotation: float = 0.0, translation: float | None = None) -> None:
        """Place the actuators (rad, m; translation defaults to the one closest to 0), relax
        the hysteresis, restart the noise from its seed and the clock from 0."""
        low, high = self.parameters.translation_limits
        translation = min(max(0.0 if translation is None else _number('translation', translation),
                              low), high)
        self.indexer.place(_number('rotation', rotation))
        self.screw.place(translation)
        reset = getattr(self.twist_model, 'reset', None)
        if callable(reset):
            reset()
        self.time = 0.0
        self.true_twist = float(self.twist_model(self.indexer.position, self.screw.position))
        self.hysteresis.reset(self.true_twist)
        self.friction.reset(self.true_twist)

    def command(self, rotation: float | None = None, translation: float | None = None) -> CommandResult:
        """Set new targets (rad, m); None keeps an axis's target. A translation past an end
        stop drives to the stop and is reported in the result's ``clamped``."""
        if rotation is not None:
            self.indexer.command(rotation)
        requested = None
        if translation is not None:
            requested = _number('translation', translation)
            self.screw.command(requested)
        return CommandResult(self.indexer.target, self.screw.target, requested)

    def step(self, dt: float) -> PlantReading:
        """Advance ``dt`` s: actuators at their rates, then, if either moved, the true twist,
        hysteresis and friction along the path. Returns the new reading."""
        dt = _number('dt', dt)
        if dt < 0.0:
            raise ValueError(f'dt: must not be negative, got {dt}')
        before = (self.indexer.position, self.screw.position)
        self.indexer.step(dt)
        self.screw.step(dt)
        self.time += dt
        if (self.indexer.position, self.screw.position) != before:
            self.true_twist = float(self.twist_model(self.indexer.position, self.screw.position))
            self.friction.update(self.hysteresis.update(self.true_twist))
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


# --------------------------------------------------------------------------- sweeps

def sweep_readings(plant: RigPlant, inputs_rad: Iterable[float], dwell_s: float = 0.0,
                   dt: float = 1e-3, translation: float | None = None) -> np.ndarray:
    """Command each input rotation (rad) in turn, step ``dt`` s until settled, wait
    ``dwell_s`` s, and record the disk reading (rad). Returns an array, one per input."""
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
    forward leg of an up-then-down sweep (split at the largest input)."""
    x = np.asarray(list(inputs_rad), dtype=float)
    y = np.asarray(list(readings_rad), dtype=float)
    turn = int(np.argmax(x))
    forward = np.interp(x[turn + 1:], x[:turn + 1], y[:turn + 1])
    return float(np.max(np.abs(forward - y[turn + 1:]))) if turn + 1 < len(x) else 0.0
