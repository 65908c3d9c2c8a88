"""Keeping the rig's and the model's histories together (the part of a run that resets them).

The rig's hysteresis and the model node's predicted reading both remember the input path,
so they must start together; :class:`HistoryResets` is the part an
:class:`~ctr_rig_driver.experiment.run.ExperimentRun` holds that resets both at the start of a
run and after a fault, and rebuilds a restarted model node's history from the dominant
turning points of the path so far (rate independence makes the replay exact).
"""
from __future__ import annotations

import math
import time

from ..rig import ROTATION_TOLERANCE
from .rig_link import MODEL_RESET_HISTORY, RIG_RESET

__all__ = ['HistoryResets', 'SERVICE_TIMEOUT']

SERVICE_TIMEOUT = 2.0  # s: a node already in the graph offers its services by then


class HistoryResets:
    """The run's resets, with what its run hands it: the link to the rig, the input path
    (input_path.InputPath), the protocol, the options, the record, and the run's ``wait``
    (predicate, timeout), ``answered`` (mark, rotation, timeout: whether the model answered
    and the rig settled) and ``warn_once`` (key, text).
    """

    def __init__(self, link, path, protocol, ns, record, wait, answered, warn_once):
        self.link, self.path, self.protocol, self.ns, self.record = link, path, protocol, ns, record
        self.wait, self._answered, self._warn_once = wait, answered, warn_once

    def rig_where_left(self) -> bool:
        """Whether the rig's latest joint state shows it at the last commanded rotation."""
        joints = self.link.joints
        rotation = joints[-1][1] if joints else math.nan
        return not math.isfinite(rotation) or abs(rotation - self.path.current) <= 2 * ROTATION_TOLERANCE

    def _bring_model_to(self, rotation: float) -> None:
        """Command ``rotation`` unless the model is there; wait until the model has predicted
        for it at the run's translation (and the rig has settled on it).
        """
        link = self.link
        translation = self.protocol.translation
        here = link.model_rotation if math.isfinite(link.model_rotation) else self.path.current
        if here != rotation:
            self._answered(link.command_rotation(rotation), rotation,
                           max(self.ns.settle_timeout, 10.0))
        elif link.model_count:   # a model node that publishes its joint states
            self.wait(lambda: link.model_at(rotation, translation), SERVICE_TIMEOUT)

    def reset_together(self, why: str, step: int) -> None:
        """Reset the rig (rotation 0, relaxed) and the model's history at the same input."""
        link = self.link
        entry = {'step': step, 'why': why}
        rig = link.call_trigger(RIG_RESET, self.wait, SERVICE_TIMEOUT)
        entry['rig'] = rig[1] if rig else None
        if rig is None or not rig[0]:
            self._warn_once('rig', f'the rig offers no {RIG_RESET} (std_srvs/Trigger)'
                            + (f' or refused it ({rig[1]})' if rig else '')
                            + ': its hysteresis starts from wherever it is')
            joints = link.joints
            origin = joints[-1][1] if joints and math.isfinite(joints[-1][1]) else self.path.current
        else:
            origin = 0.0
            mark = link.seq  # the reset puts the rotation at 0 at once: wait to see it there
            self.wait(lambda: link.settled(mark, 0.0, None, 1), max(self.ns.settle_timeout, 5.0))
        self._bring_model_to(origin)
        entry['model'] = self._reset_model_history(True)
        self.path.reset(origin)
        entry['origin_deg'] = math.degrees(origin)
        self.record.resets.append(entry)

    def _reset_model_history(self, ready: bool) -> str | None:
        """Call the model's reset_history (when ``ready``: the model is where the rig is);
        returns its answer, warning once when there is none or it was refused.
        """
        model = self.link.call_trigger(MODEL_RESET_HISTORY, self.wait, SERVICE_TIMEOUT) \
            if ready else None
        if model is None or not model[0]:
            self._warn_once('model', f'the model node offers no {MODEL_RESET_HISTORY} '
                            '(std_srvs/Trigger)' + (f' or refused it ({model[1]})' if model else '')
                            + ': its predicted reading keeps its own history')
        return model[1] if model else None

    def rebuild_model_history(self, step: int, model_mark: int) -> None:
        """A restarted model node: reset at the run's start, then the turning points again,
        the rig settling on each. ``model_mark``: the model joint states received before
        the restart.
        """
        link = self.link
        entry = {'step': step, 'why': 'the model node restarted (history rebuilt)'}
        origin, translation = self.path.origin, self.protocol.translation
        # The new node starts where it is configured to and must be at the origin to reset.
        # Its first predictions may go out before this link has matched it, so the
        # translation (where the rig already is) is sent again until one is heard.
        deadline = time.monotonic() + max(self.ns.settle_timeout, 10.0)
        while not (link.model_count > model_mark and link.model_at(origin, translation)) \
                and time.monotonic() < deadline:
            link.command_translation(translation)
            self.wait(lambda: link.model_count > model_mark and link.model_at(origin, translation),
                      0.5)
        entry['model'] = self._reset_model_history(
            link.model_count > model_mark and link.model_at(origin, translation))
        replay = self.path.replay()
        for rotation in replay:
            mark = link.command_rotation(rotation)
            self.path.push(rotation)
            self._answered(mark, rotation, self.ns.settle_timeout)
        entry['replayed_deg'] = [math.degrees(r) for r in replay]
        self.record.resets.append(entry)
