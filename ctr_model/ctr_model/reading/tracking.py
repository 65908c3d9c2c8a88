"""The history of the disk reading through every accepted command, at the cost of its
turning points.

The reading model (``ctr_model.reading.model``) is rate-independent: after a monotone
move of the elastic twist its state depends only on where the move ends. Along a
monotone move of the rotation at one translation the elastic twist is monotone too (a
continued equilibrium moves with the input, and a snap jumps in the direction of travel),
so the commands inside such a move change nothing that its last command does not. The
history therefore solves the elastic twist (a twist-only solve, following the branch) of
the commands where the rotation turns back or the translation changes, and of the newest
command, whose full prediction supplies it; the commands in between are skipped, whether
they were predicted or superseded. Replaying only the turning points of a path gives
the state of the whole path.

Pure Python over the core: the owner supplies ``model_at(translation)`` (the reading model
at a translation, m) and ``elastic_twist_at(rotation, translation)`` (rad, following the
branch of the last solve).

Other inputs (N tubes, a tip load: docs/model.md §14), where the twist is not known to move
monotonically with one joint, come as ``(key, translation)`` with any hashable non-number
``key`` in place of the rotation (the owner's whole input; ``translation`` the one the
reading model is taken at): every such input is a turning point, folded in when the next
one comes, and ``elastic_twist_at(key, translation)`` solves it.

Test hook: ``fail_above`` (rad; the model node takes it from the environment variable
``CTR_MODEL_TEST_HISTORY_FAILS_ABOVE``, :data:`FAULT_ENV`) makes every fold to an elastic
twist above it raise :class:`HistoryFault`, so the tests can make the history fail on
purpose in a node running in its own process. Unset, nothing changes.
"""
from __future__ import annotations

from collections.abc import Callable

from .model import ReadingModel, ReadingState, advance, relaxed_state

__all__ = ['ReadingHistory', 'ReadingModels', 'HistoryFault', 'FAULT_ENV']

FAULT_ENV = 'CTR_MODEL_TEST_HISTORY_FAILS_ABOVE'
"""Environment variable of the test hook: the history fails above this elastic twist (rad)."""


class HistoryFault(RuntimeError):
    """The failure the test hook makes on purpose."""


def _sign(value: float) -> int:
    return (value > 0.0) - (value < 0.0)


def _number(value) -> bool:
    """Whether an input's rotation is a number (a move along it may be monotone)."""
    return isinstance(value, (int, float))


class ReadingHistory:
    """Where the reading's history stands, advanced command by command.

    ``state`` is the ReadingState at the ``anchor`` input (rotation rad, translation m);
    ``pending`` is the newest command not folded in yet, reached from the anchor by one
    monotone move. ``steps`` counts the moves folded in, ``solves`` the twist-only solves
    they needed.
    """

    def __init__(self, model_at: Callable[[float], ReadingModel],
                 elastic_twist_at: Callable[[float, float], float],
                 fail_above: float | None = None):
        self.model_at = model_at
        self.elastic_twist_at = elastic_twist_at
        self.fail_above = fail_above
        self.state: ReadingState | None = None
        self.anchor: tuple[float, float] | None = None
        self.pending: tuple[float, float] | None = None
        self._direction = 0
        self.steps = 0
        self.solves = 0

    def relax(self, rotation: float, translation: float, elastic_twist: float) -> ReadingState:
        """Forget the path: every play centred on ``elastic_twist`` (rad) at this input."""
        self.state = relaxed_state(self.model_at(translation), elastic_twist)
        self.anchor = (rotation, translation)
        self.pending = None
        self._direction = 0
        return self.state

    def push(self, rotation: float, translation: float) -> None:
        """An accepted command (the joint values it leaves the robot at)."""
        if self.state is None:
            return
        pending = self.pending
        if pending == (rotation, translation):   # the same input again moves nothing
            return
        if pending is not None:
            anchor = self.anchor
            if (translation == pending[1] == anchor[1] and _number(rotation) and _number(pending[0])
                    and _number(anchor[0])):
                step = _sign(rotation - pending[0])
                if step == 0 or self._direction == 0 or step == self._direction:
                    self._direction = self._direction or step
                    self.pending = (rotation, translation)
                    return
            self.solves += 1
            self._fold(pending, self.elastic_twist_at(*pending))   # a turning point
        self.pending = (rotation, translation)
        anchor = self.anchor
        self._direction = (_sign(rotation - anchor[0]) if translation == anchor[1] and _number(rotation)
                           and _number(anchor[0]) else 0)

    def commit(self, rotation: float, translation: float, elastic_twist: float) -> ReadingState | None:
        """The newest command was solved, its elastic twist ``elastic_twist`` (rad): fold
        it in (a prediction not made for a command, e.g. after a parameter change, moves
        nothing). Returns the state.
        """
        if self.state is None:
            return None
        if self.pending is not None and self.pending != (rotation, translation):
            self.solves += 1
            self._fold(self.pending, self.elastic_twist_at(*self.pending))
        if self.pending is not None or (rotation, translation) != self.anchor:
            self._fold((rotation, translation), elastic_twist)
        return self.state

    def _fold(self, joints: tuple[float, float], elastic_twist: float) -> None:
        if self.fail_above is not None and elastic_twist > self.fail_above:
            raise HistoryFault(f'elastic twist {elastic_twist:.6g} rad is above '
                               f'{self.fail_above:g} rad (test hook {FAULT_ENV})')
        self.state = advance(self.model_at(joints[1]), self.state, elastic_twist)
        self.anchor = joints
        self.pending = None
        self._direction = 0
        self.steps += 1


class ReadingModels:
    """The configured reading model at each translation (m), from ``build(translation)``
    (moment friction takes its contact from the tubes there unless the contact is given).
    Kept by translation; where ``build`` raises ValueError (e.g. a bistable overlap) the
    last model stays, counted in ``failures`` and passed to ``warn`` as one line.
    """

    KEPT = 256   # translations remembered at most

    def __init__(self, kind: str, build: Callable[[float], ReadingModel],
                 warn: Callable[[str], None]):
        self.kind = kind
        self.build = build
        self.warn = warn
        self.failures = 0
        self.current: ReadingModel | None = None
        self._by_translation: dict[float, ReadingModel] = {}

    def at(self, translation: float) -> ReadingModel:
        model = self._by_translation.get(translation)
        if model is None:
            try:
                model = self.build(translation)
            except ValueError as exc:
                self.failures += 1
                self.warn(f'reading model at translation {translation} m: {exc}; keeping the '
                          'last one')
                model = self.current
            if len(self._by_translation) >= self.KEPT:
                self._by_translation.clear()
            self._by_translation[translation] = model
        self.current = model
        return model
