"""Pairing a recorded experiment into steps: each input with its settled reading and model.

Works on any rosbag2 bag holding the contract's topics, whoever recorded it (this
project's recorder or ``ros2 bag record`` on a real rig). Everything is paired from the
bag itself, never from the runner's state:

* steps: each rotation command (``ROTATION_COMMAND`` Float64, or ``JOINT_COMMANDS``
  naming ``inner_rotation``) opens a step that lasts until the next command (the last one
  until the end of the bag). A bag without commands (a rig turned by hand) is split into
  the plateaus of the rig's measured rotation instead.
* reading: the disk reading (``RIG_DISK_READING_STAMPED`` paired by stamp, else
  ``RIG_DISK_READING``) of the last rig sample (``RIG_JOINT_STATES``) that shows the rig
  settled on the commanded input (``ctr_rig_driver.rig``), in the run of such samples
  after the command (see ``extract_steps``). A step where the rig never got there is
  *unsettled*: kept in twist.csv, left out of the statistics.
* model prediction: the ``MODEL_DISTAL_TWIST`` (the elastic twist) the model made for the
  step's input (paired with ``MODEL_JOINT_STATES``, the joint values of each prediction:
  one each per prediction), else the last twist of the step; where the bag has none (the
  model node skips superseded commands), the mechanics core's twist for the configured
  tubes, under the step's load.
* load: the tip wrench each step's prediction was made for (``MODEL_TIP_WRENCH``, the
  model's echo, paired like the twist), else the latest one before its command (the echo,
  else ``TIP_WRENCH``), zero in a bag without any; and the gravity on the tubes' weight the
  caller knows of (experiment.json). A loaded run's steps also carry the core's free
  (unloaded) prediction, for the comparison.
* predicted reading: the ``MODEL_DISK_READING`` the model node made for the step's input,
  paired the same way; NaN where the bag has none. Never computed here: it carries the
  history the model node kept, which is what is being tested.
* direction: +1 (forward, counter-clockwise) where the input rises, -1 where it falls; a
  repeated input takes the direction of the next change (so 0 -> 360 is forward including
  both ends, 359 -> 0 reverse). Any path: a leg is a run of steps in one direction; a
  repetition starts where the input, back at its first value, turns forward again.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ctr_model.params import load_tube_set
from ctr_msgs_py import contract

from ..bag import read as bag_read
from ..elastic import Load
from ..rig import DEGREE, at_rest, on_target
from .calibration import model_twist

__all__ = ['AnalysisError', 'TOPICS', 'Steps', 'read_experiment_bag', 'extract_steps']

TOPICS = (contract.ROTATION_COMMAND, contract.JOINT_COMMANDS, contract.TRANSLATION_COMMAND,
          contract.RIG_JOINT_STATES, contract.RIG_DISK_READING,
          contract.RIG_DISK_READING_STAMPED, contract.MODEL_DISTAL_TWIST,
          contract.MODEL_JOINT_STATES, contract.MODEL_DISK_READING, contract.TIP_WRENCH,
          contract.MODEL_TIP_WRENCH)


class AnalysisError(Exception):
    """A bag that cannot be analysed; ``str()`` is one line."""


@dataclass
class Steps:
    """One entry per protocol step. Angles rad, translation m, times s since the epoch."""

    time: np.ndarray
    input: np.ndarray
    translation: np.ndarray
    direction: np.ndarray
    repetition: np.ndarray
    reading: np.ndarray
    model: np.ndarray
    settled: np.ndarray
    model_source: str = 'bag'
    """'bag': predictions from MODEL_DISTAL_TWIST; 'core': computed here; 'mixed'."""
    segmentation: str = 'commands'
    """'commands' or 'plateaus' (no commands in the bag)."""
    model_in_bag: np.ndarray | None = None
    """Per step: whether the prediction came from the bag (else from the core)."""
    predicted_reading: np.ndarray | None = None
    """Per step: the model node's predicted disk reading from the bag, rad (NaN: none)."""
    leg: np.ndarray | None = None
    """Per step: the leg (1-based), a run of steps in one direction."""
    wrench: np.ndarray | None = None
    """Per step (n, 6): the tip wrench in force (fx, fy, fz, mx, my, mz; N and N m, base
    frame): the one the step's prediction was made for (``MODEL_TIP_WRENCH``), else the
    latest sent before its command (``TIP_WRENCH``); zero without any."""
    gravity: tuple | None = None
    """The gravity on the tubes' own weight (m/s^2) the run's model had, where known (the
    runner's experiment.json); None: none."""
    free_model: np.ndarray | None = None
    """Per step, a loaded run only: the core's prediction without the load (rad)."""

    def __post_init__(self):
        if self.predicted_reading is None:
            self.predicted_reading = np.full(self.input.shape, np.nan)
        if self.leg is None:
            self.leg = legs_of(self.direction)
        if self.wrench is None:
            self.wrench = np.zeros((self.input.size, 6))

    @property
    def loaded(self) -> bool:
        """Whether the run was under a load: a tip wrench at some step, or gravity."""
        return bool(np.any(self.wrench != 0.0)) or bool(self.gravity is not None and any(self.gravity))

    def load_of(self, selection=None):
        """The load of the steps ``selection`` picks (all by default), as ``model_twist``
        takes it: None unloaded, one Load when it is the same at every step, else one each.
        """
        wrench = self.wrench if selection is None else self.wrench[selection]
        if not self.loaded:
            return None
        rows = {tuple(row) for row in wrench.tolist()}
        if len(rows) <= 1:
            return Load(next(iter(rows)) if rows else None, self.gravity)
        return [Load(row, self.gravity) for row in wrench.tolist()]

    def __len__(self) -> int:
        return int(self.input.size)

    @property
    def error(self) -> np.ndarray:
        """reading - model, rad (NaN where either is missing or the step is unsettled)."""
        return np.where(self.settled, self.reading - self.model, np.nan)

    @property
    def reading_error(self) -> np.ndarray:
        """reading - predicted reading, rad (NaN where either is missing or unsettled)."""
        return np.where(self.settled, self.reading - self.predicted_reading, np.nan)

    @property
    def has_predicted_reading(self) -> bool:
        return bool(np.any(np.isfinite(self.predicted_reading)))

    @property
    def repetitions(self) -> int:
        return int(self.repetition.max()) if len(self) else 0


def read_experiment_bag(path: str | Path) -> dict[str, list]:
    """The contract's experiment topics of the bag at ``path``; AnalysisError if unreadable."""
    path = Path(path)
    if not (path / 'metadata.yaml').is_file():
        raise AnalysisError(f'{path}: not a rosbag2 bag folder (no metadata.yaml)')
    try:
        return bag_read.read_bag(path, TOPICS)
    except Exception as exc:  # rosbags raises several types for damaged bags
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise AnalysisError(f'{path}: cannot read the bag ({why})') from None


def _joint_commands(bag, joint: str) -> tuple[np.ndarray, np.ndarray]:
    t, values = bag_read.joint_state_series(bag, contract.JOINT_COMMANDS, [joint])
    keep = np.isfinite(values[:, 0])
    return t[keep], values[keep, 0]


def _commands(bag, float_topic: str, joint: str) -> tuple[np.ndarray, np.ndarray]:
    t1, v1 = bag_read.float64_series(bag, float_topic)
    t2, v2 = _joint_commands(bag, joint)
    t = np.concatenate([t1, t2])
    v = np.concatenate([v1, v2])
    order = np.argsort(t, kind='stable')
    return t[order], v[order]


def _stamp_ns(msg) -> int:
    return int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec)


def _rig_ticks(bag) -> dict[str, np.ndarray]:
    """The rig's samples, one per joint state, in the order the rig published them.

    ``t``: bag log time, s; ``rotation``, ``rotation_velocity`` (NaN if not published),
    ``translation``; ``disk``: the disk reading of the same sample, rad: from
    RIG_DISK_READING_STAMPED by header stamp when the bag has it, else the RIG_DISK_READING
    received next after the joint state (the driver publishes the joint states first), else
    the latest before it; NaN where there is none.
    """
    items = bag.get(contract.RIG_JOINT_STATES, [])
    t, pos = bag_read.joint_state_series(bag, contract.RIG_JOINT_STATES,
                                      [contract.INNER_ROTATION, contract.INNER_TRANSLATION])
    vel = np.full(len(items), np.nan)
    stamps = np.zeros(len(items), dtype=np.int64)
    for row, (_, msg) in enumerate(items):
        stamps[row] = _stamp_ns(msg)
        names = list(msg.name)
        if contract.INNER_ROTATION in names:
            i = names.index(contract.INNER_ROTATION)
            if i < len(msg.velocity):
                vel[row] = msg.velocity[i]
    disk = np.full(len(items), np.nan)
    stamped = bag.get(contract.RIG_DISK_READING_STAMPED, [])
    by_stamp = {}
    for _, msg in stamped:
        names = list(msg.name)
        if contract.DISK_READING_JOINT in names:
            i = names.index(contract.DISK_READING_JOINT)
            if i < len(msg.position) and _stamp_ns(msg) != 0:
                by_stamp[_stamp_ns(msg)] = float(msg.position[i])
    if by_stamp and stamps.any():
        disk = np.array([by_stamp.get(int(s), np.nan) for s in stamps])
    t_disk, v_disk = bag_read.float64_series(bag, contract.RIG_DISK_READING)
    missing = np.isnan(disk)
    if missing.any() and t_disk.size:
        nxt = np.searchsorted(t_disk, t, side='left')  # first reading at or after the state
        bound = np.append(t[1:], np.inf)               # ... and before the next state
        pick = np.where((nxt < t_disk.size) & (t_disk[np.minimum(nxt, t_disk.size - 1)] < bound),
                        nxt, nxt - 1)
        ok = missing & (pick >= 0)
        disk[ok] = v_disk[pick[ok]]
    return {'t': t, 'rotation': pos[:, 0], 'translation': pos[:, 1],
            'rotation_velocity': vel, 'disk': disk}


def _disk(bag) -> tuple[np.ndarray, np.ndarray]:
    t, v = bag_read.float64_series(bag, contract.RIG_DISK_READING)
    if t.size == 0:
        t, pos = bag_read.joint_state_series(bag, contract.RIG_DISK_READING_STAMPED,
                                          [contract.DISK_READING_JOINT])
        v = pos[:, 0]
    return t, v


def _plateaus(t: np.ndarray, rotation: np.ndarray, velocity: np.ndarray, tol: float):
    """Steps from the rig's own motion: runs of samples at rest at one position.

    Returns (start times, end times, positions): a step ends at the first sample after its
    run (the rig moving again), so the disk reading published with its last still sample
    belongs to it.
    """
    still = np.isfinite(rotation) & np.array([at_rest(v) or not np.isfinite(v) for v in velocity],
                                             dtype=bool)
    starts, ends, values = [], [], []
    i = 0
    while i < t.size:
        if not still[i]:
            i += 1
            continue
        j = i
        while j + 1 < t.size and still[j + 1] and on_target(rotation[j + 1], rotation[i], tol):
            j += 1
        end = t[j + 1] if j + 1 < t.size else np.inf
        if j > i:  # at least two samples at rest: a plateau
            starts.append(t[i])
            ends.append(end)
            values.append(rotation[i])
        i = j + 1
    return np.asarray(starts), np.asarray(ends), np.asarray(values)


def legs_of(direction: np.ndarray) -> np.ndarray:
    """Leg number (1-based) per step: a new leg wherever the direction changes."""
    direction = np.asarray(direction)
    if direction.size == 0:
        return np.zeros(0, dtype=int)
    return 1 + np.concatenate([[0], np.cumsum(direction[1:] != direction[:-1])]).astype(int)


def _directions(inputs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(direction, repetition) per step: +1 where the input rose to this step, -1 where it
    fell; a repeated input (and the first step) takes the direction of the next change,
    forward if none follows. A repetition starts at a reverse -> forward turn at the first
    step's input (the paper's protocol: back at 0 deg; reversals inside the range do not
    start one).
    """
    n = inputs.size
    change = np.sign(np.diff(inputs)).astype(int)  # change[i]: from step i to step i + 1
    upcoming = np.zeros(n, dtype=int)  # upcoming[i]: first nonzero change[k], k >= i
    nxt = 0
    for i in range(n - 1, -1, -1):
        if i < n - 1 and change[i] != 0:
            nxt = change[i]
        upcoming[i] = nxt
    direction = np.zeros(n, dtype=int)
    for i in range(n):
        came = change[i - 1] if i > 0 else 0
        direction[i] = came or upcoming[i] or (direction[i - 1] if i > 0 else 1)
    repetition = np.ones(n, dtype=int)
    for i in range(1, n):
        again = direction[i - 1] < 0 < direction[i] and abs(inputs[i] - inputs[0]) <= 1e-9
        repetition[i] = repetition[i - 1] + (1 if again else 0)
    return direction, repetition


def _wrench_series(bag, topic: str) -> tuple[np.ndarray, np.ndarray]:
    """(log times s, (n, 6) wrenches) of a WrenchStamped topic."""
    items = bag.get(topic, [])
    t = np.array([t_ns for t_ns, _ in items], dtype=float) * 1e-9
    values = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z, m.wrench.torque.x,
                        m.wrench.torque.y, m.wrench.torque.z] for _, m in items], dtype=float)
    return t, values.reshape(len(items), 6)


def _latest_before(t_series: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Per time of ``t``, the last row of ``values`` logged before it (zero before any)."""
    k = np.searchsorted(t_series, t, side='right') - 1
    out = np.zeros((t.size, values.shape[1] if values.ndim == 2 else 6))
    ok = k >= 0
    out[ok] = values[k[ok]]
    return out


def _step_wrenches(bag, solved, t_cmd, cmd) -> np.ndarray:
    """(n, 6): the wrench each step's prediction was made for (the model's echo, paired as
    the twist is), else the latest echo, else the latest wrench sent, before the command.
    """
    t_echo, echo = _wrench_series(bag, contract.MODEL_TIP_WRENCH)
    t_sent, sent = _wrench_series(bag, contract.TIP_WRENCH)
    if echo.size:
        before = _latest_before(t_echo, echo, t_cmd)
        out = np.column_stack([_paired(t_echo, echo[:, k], solved, t_cmd, cmd)
                               if solved[0].size else np.full(t_cmd.size, np.nan) for k in range(6)])
        return np.where(np.isnan(out), before, out)
    return _latest_before(t_sent, sent, t_cmd)


def extract_steps(bag, tubes=None, resolution: float = DEGREE, gravity=None) -> Steps:
    """Pair each protocol step's input with its settled reading and model prediction.

    A step's reading is the disk reading of the last rig sample at rest at the commanded
    input (within half the indexer's resolution) in the run of such samples that starts
    after its command. The run may reach past the next command as long as the rig has not
    moved yet (bag log times are receive times, and the sample the runner settled on can
    reach the recorder just after the next command does), but not past the command after.

    Args:
        bag: ``read_experiment_bag`` result (topic -> [(t_ns, msg)]).
        tubes: the tubes for the core's predictions where the bag has none (loaded from the
            default config if needed).
        resolution: the indexer's resolution, rad.
        gravity: the gravity (m/s^2) on the tubes' weight the run's model had (None: none):
            the core's predictions are made under it and each step's tip wrench.
    """
    t_cmd, cmd = _commands(bag, contract.ROTATION_COMMAND, contract.INNER_ROTATION)
    ticks = _rig_ticks(bag)
    t_js, rot, vel = ticks['t'], ticks['rotation'], ticks['rotation_velocity']
    t_model, model_values = bag_read.float64_series(bag, contract.MODEL_DISTAL_TWIST)
    tol = 0.5 * resolution
    segmentation = 'commands'
    ends = np.append(t_cmd[1:], np.inf)
    if t_cmd.size == 0:
        t_cmd, ends, cmd = _plateaus(t_js, rot, vel, tol)
        segmentation = 'plateaus'
    if t_cmd.size == 0:
        raise AnalysisError('no steps: the bag has no rotation commands '
                            f'({contract.ROTATION_COMMAND}, {contract.JOINT_COMMANDS}) and '
                            f'no rig joint states ({contract.RIG_JOINT_STATES}) to segment')
    t_disk, disk = _disk(bag)
    if t_disk.size == 0:
        raise AnalysisError(f'no disk readings ({contract.RIG_DISK_READING} or '
                            f'{contract.RIG_DISK_READING_STAMPED}) in the bag')
    n = t_cmd.size
    hard_ends = np.append(ends[1:], np.inf) if segmentation == 'commands' else ends
    reading = np.full(n, np.nan)
    prediction = np.full(n, np.nan)
    translation = np.full(n, np.nan)
    settled = np.zeros(n, dtype=bool)
    previous = np.append(np.nan, rot[:-1])
    rest = np.array([at_rest(v, r, p) for v, r, p in zip(vel, rot, previous)], dtype=bool)
    usable = rest & np.isfinite(ticks['disk'])
    # The model publishes its twist, its reading and the joint values it solved for
    # together, once per solve: pair them, so a late prediction still finds its input.
    t_mj, model_joints = bag_read.joint_state_series(bag, contract.MODEL_JOINT_STATES,
                                                  [contract.INNER_ROTATION])
    stamps, _ = bag_read.joint_state_series(bag, contract.MODEL_JOINT_STATES, [],
                                            use_header_stamp=True)
    solved = (t_mj, model_joints[:, 0], np.where(stamps > 0.0, stamps, t_mj))
    model = _paired(t_model, model_values, solved, t_cmd, cmd)
    t_pred, predicted = bag_read.float64_series(bag, contract.MODEL_DISK_READING)
    predicted_reading = _paired(t_pred, predicted, solved, t_cmd, cmd)
    if predicted_reading is None:
        predicted_reading = np.full(n, np.nan)
    for i in range(n):
        if t_js.size:
            j = int(np.searchsorted(t_js, t_cmd[i], side='left'))
            first = last = None
            while j < t_js.size and t_js[j] < hard_ends[i]:
                at = usable[j] and on_target(rot[j], cmd[i], tol)
                if at:
                    first = j if first is None else first
                    last = j
                elif first is not None or t_js[j] >= ends[i]:
                    break  # moved on after settling, or the next step has begun
                j += 1
            if last is not None:
                reading[i] = ticks['disk'][last]
                translation[i] = ticks['translation'][last]
                settled[i] = True
            else:
                k = int(np.searchsorted(t_js, ends[i], side='left')) - 1
                if k >= 0 and np.isfinite(ticks['disk'][k]) and t_js[k] >= t_cmd[i]:
                    reading[i] = ticks['disk'][k]  # kept for the record, not for statistics
                    translation[i] = ticks['translation'][k]
        else:  # no joint states: the last disk reading of the step, taken as settled
            a, b = np.searchsorted(t_disk, [t_cmd[i], ends[i]], side='left')
            if b > a:
                reading[i] = disk[b - 1]
                settled[i] = True
        if model is not None:
            prediction[i] = model[i]
        else:   # no joint states to pair with: the last twist of the step
            a, b = np.searchsorted(t_model, [t_cmd[i], ends[i]], side='left')
            if b > a:
                prediction[i] = model_values[b - 1]
    if np.all(np.isnan(translation)):
        _, tr = _commands(bag, contract.TRANSLATION_COMMAND, contract.INNER_TRANSLATION)
        translation[:] = tr[-1] if tr.size else 0.0
    translation = np.where(np.isnan(translation), np.nanmedian(translation), translation)
    wrench = _step_wrenches(bag, solved, t_cmd, cmd)
    gravity = None if gravity is None or not any(gravity) else tuple(float(g) for g in gravity)
    direction, repetition = _directions(cmd)
    steps = Steps(time=t_cmd, input=cmd, translation=translation, direction=direction,
                  repetition=repetition, reading=reading, model=prediction, settled=settled,
                  segmentation=segmentation, predicted_reading=predicted_reading, wrench=wrench,
                  gravity=gravity)
    missing = np.isnan(prediction)
    steps.model_in_bag = ~missing
    if missing.any() or steps.loaded:
        tubes = tubes if tubes is not None else load_tube_set()
        d = float(np.median(translation))
    if missing.any():
        prediction[missing] = model_twist(tubes, cmd, d, load=steps.load_of())[missing]
        steps.model_source = 'core' if missing.all() else 'mixed'
    if steps.loaded:
        steps.free_model = model_twist(tubes, cmd, d)
    return steps


# s: how much later than the model node received a command the recorder may log it and
# still be taken for the command answered (the recorder and the model node take it on
# their own subscriptions); below the time between two commands of a protocol
_REORDER = 2e-3
# s: how much later than that the recorder, behind, may log the command answered
_RECORDER_LAG = 0.05
# s: how long a model node behind may take to answer a command
_PAIRING_WINDOW = 1.0


def _paired(t_series, values, solved, t_cmd, cmd):
    """Per step, the value of the series (a prediction of the model node) made for the
    step's command, NaN where there is none; None without the model's joint states.

    ``solved``: the model's joint states (log times, rotations, stamps), one per prediction:
    the joint values it predicted for, stamped with the command's stamp or when the node
    received it (paired with the series in order when the counts agree, else the nearest
    in time, as some are missing when the recording started late). Predictions answer
    commands in order, each the newest the node had received (the ones in between are
    superseded). So a prediction goes to the last command after the one answered before
    that has its value and was logged by its stamp (within _REORDER, and at most
    _PAIRING_WINDOW before it); failing that (the recorder behind), to the next command
    logged, if it has that value and came within _RECORDER_LAG. A prediction no command
    asked for (at start, after a reset or a translation command) finds none.
    """
    t_joints, joints, stamps = solved
    if not (t_joints.size and t_series.size):
        return None
    if t_joints.size == t_series.size:
        index = np.arange(t_series.size)
    elif t_joints.size == 1:
        index = np.zeros(t_series.size, dtype=int)
    else:
        k = np.clip(np.searchsorted(t_joints, t_series), 1, t_joints.size - 1)
        index = np.where(np.abs(t_joints[k - 1] - t_series) <= np.abs(t_joints[k] - t_series),
                         k - 1, k)
    out = np.full(cmd.size, np.nan)
    first = 0
    for value, rotation, stamp in zip(values, joints[index], stamps[index]):
        a = max(int(np.searchsorted(t_cmd, stamp - _PAIRING_WINDOW)), first)
        by_stamp = int(np.searchsorted(t_cmd, stamp + _REORDER, side='right'))
        within = int(np.searchsorted(t_cmd, stamp + _RECORDER_LAG, side='right'))
        hit = a + np.flatnonzero(np.abs(cmd[a:within] - rotation) <= 1e-9)
        if not hit.size:
            continue
        before = hit[hit < by_stamp]
        if before.size:
            m = int(before[-1])
        elif hit[0] == by_stamp:   # the next command logged: the recorder was behind
            m = int(hit[0])
        else:                      # a later command of the same value asked for another
            continue
        out[m] = value
        first = m + 1
    return out
