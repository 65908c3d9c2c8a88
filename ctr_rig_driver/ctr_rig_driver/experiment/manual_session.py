"""The person-in-the-loop protocol without ROS: what a typed line means, how a reading on
the 0-360 disk is unwrapped, what to tell the person, and the order of the questions
(``experiment.manual`` is the publishing side).
"""
from __future__ import annotations

from dataclasses import dataclass
import math
import os
import select

__all__ = ['DISK_SCALE_DEG', 'Refused', 'Reading', 'ReadAgain', 'Stop', 'parse_answer',
           'unwrap', 'instruction', 'ManualSession', 'LineReader', 'POLL_S']

DISK_SCALE_DEG = 360.0
"""deg: the graduated disk's scale, 0 to 360 (360 is 0)."""

ANSWERS = 'degrees 0 to 360, u: the previous step again, q: stop'
POLL_S = 0.05                # how often the runner looks at its children while a person types


class Refused(ValueError):
    """A typed line that is not an answer; ``str()`` is the one line the person sees."""


@dataclass(frozen=True)
class Reading:
    """A reading taken: ``step`` (0-based), as typed and unwrapped, deg."""

    step: int
    typed_deg: float
    reading_deg: float
    again: bool = False


@dataclass(frozen=True)
class ReadAgain:
    """``u``: step ``step`` (0-based) is asked again."""

    step: int


@dataclass(frozen=True)
class Stop:
    """``q``: stop at step ``step`` (0-based)."""

    step: int


def parse_answer(text: str) -> float | str:
    """A typed line -> the disk reading in degrees (0 to 360), or ``'u'`` or ``'q'``.

    Raises Refused with one line for anything else (an empty line, a word, NaN, a value
    off the disk's scale).
    """
    word = text.strip()
    if word.lower() in ('u', 'q'):
        return word.lower()
    if not word:
        return _refuse(f'no reading typed ({ANSWERS})')
    try:
        value = float(word)
    except ValueError:
        return _refuse(f'{word!r} is not a disk reading ({ANSWERS})')
    if not math.isfinite(value):
        return _refuse(f'{word!r} is not a disk reading ({ANSWERS})')
    if not 0.0 <= value <= DISK_SCALE_DEG:
        return _refuse(f"{word} deg is off the disk's scale (0 to {DISK_SCALE_DEG:g} deg)")
    return value


def _refuse(message: str):
    raise Refused(message)


def unwrap(typed_deg: float, reference_deg: float) -> float:
    """The reading, deg, congruent to ``typed_deg`` modulo a turn, nearest ``reference_deg``."""
    return typed_deg + DISK_SCALE_DEG * round((reference_deg - typed_deg) / DISK_SCALE_DEG)


def _deg_text(value_deg: float) -> str:
    return f'{round(value_deg, 6):g}'


def instruction(input_deg: float, direction: int) -> str:
    """What to set: ``'set the indexer to 53 deg, turning forward (CCW)'``."""
    mark = '' if 0.0 <= input_deg < DISK_SCALE_DEG else \
        f' (its {_deg_text(input_deg % DISK_SCALE_DEG)} deg mark)'
    turning = 'forward (CCW)' if direction > 0 else 'in reverse (CW)'
    return f'set the indexer to {_deg_text(input_deg)} deg{mark}, turning {turning}'


class ManualSession:
    """The order of the questions and the readings taken, for ``steps`` as
    ``Protocol.steps()`` gives them: (repetition, input rad, direction).

    ``position`` is the step being asked for; after ``u`` the step before it is asked
    again (``again``) and then ``position`` once more. Once every step is read, one last
    question (Enter, ``q`` or the end of the input: finish; ``u``: the last step again).
    ``readings`` holds the last reading of each step, deg, unwrapped.
    """

    def __init__(self, steps: list[tuple[int, float, int]]):
        self.steps = list(steps)
        self.inputs_deg = [math.degrees(x) for _, x, _ in self.steps]
        self.readings: list[float | None] = [None] * len(self.steps)
        self.position = 0
        self.again = False
        self.finished = False

    @property
    def asked(self) -> int:
        """The step (0-based) the next answer is for; ``len(steps)``: the last question."""
        return self.position - 1 if self.again else self.position

    @property
    def last_question(self) -> bool:
        return self.asked == len(self.steps)

    def label(self) -> str:
        """``'step 3/9'`` of the step asked for."""
        n = len(self.steps)
        return f'all {n} steps read' if self.last_question else f'step {self.asked + 1}/{n}'

    def prompt(self) -> str:
        """The question, for a terminal."""
        i, n = self.asked, len(self.steps)
        if self.last_question:
            return f'{self.label()}: Enter to finish, u: read step {n} again: '
        if self.again:
            return (f'{self.label()} again (the indexer at {_deg_text(self.inputs_deg[i])} deg): '
                    'disk reading [deg]: ')
        repetition, _, direction = self.steps[i]
        return (f'{self.label()} (repetition {repetition}/{self.steps[-1][0]}): '
                f'{instruction(self.inputs_deg[i], direction)}; disk reading [deg]: ')

    def reference(self, step: int) -> float:
        """Where the reading of ``step`` is expected, deg, for the unwrapping: the previous
        reading moved by the input's change (the first step: its input).
        """
        if step == 0 or self.readings[step - 1] is None:
            return self.inputs_deg[step]
        return self.readings[step - 1] + self.inputs_deg[step] - self.inputs_deg[step - 1]

    def take(self, text: str) -> Reading | ReadAgain | Stop | None:
        """Take one typed line; Refused (one line, nothing changed) if it is not an answer.
        None: the last question answered, the session is finished.
        """
        if self.last_question:
            word = text.strip().lower()
            if word in ('', 'q'):
                self.finished = True
                return None
            if word != 'u':
                raise Refused(f'{self.label()}: {text.strip()!r} is not an answer (Enter: '
                              f'finish, u: read step {len(self.steps)} again)')
        else:
            try:
                answer = parse_answer(text)
            except Refused as exc:
                raise Refused(f'{self.label()}: {exc}') from None
            if answer == 'q':
                return Stop(self.asked)
            if answer != 'u':
                step, again = self.asked, self.again
                value = unwrap(answer, self.reference(step))
                self.readings[step] = value
                if again:
                    self.again = False
                else:
                    self.position += 1
                return Reading(step, answer, value, again)
        if self.again:
            raise Refused(f'{self.label()}: u: this step is already being read again; type '
                          'its reading')
        if self.position == 0:
            raise Refused(f'{self.label()}: u: no step has been read yet')
        self.again = True
        return ReadAgain(self.asked)


class LineReader:
    """Lines from a file descriptor, waiting at most ``timeout`` s for each (select and
    os.read), so the runner keeps watching its children and the signals while a person
    types. ``read`` returns a line without its end, None when none is complete yet, and
    raises EOFError once the input has ended.
    """

    def __init__(self, fd: int):
        self.fd = fd
        self._buffer = b''
        self._ended = False

    def read(self, timeout: float) -> str | None:
        while True:
            if b'\n' in self._buffer:
                line, _, self._buffer = self._buffer.partition(b'\n')
                return line.decode('utf-8', errors='replace').rstrip('\r')
            if self._ended:
                if self._buffer:
                    line, self._buffer = self._buffer, b''
                    return line.decode('utf-8', errors='replace').rstrip('\r')
                raise EOFError
            try:
                ready, _, _ = select.select([self.fd], [], [], timeout)
                chunk = os.read(self.fd, 4096) if ready else None
            except OSError:   # a terminal that went away
                chunk = b''
            if chunk is None:
                return None
            if chunk:
                self._buffer += chunk
            else:
                self._ended = True
            timeout = 0.0


# --------------------------------------------------------------------------- publishing

