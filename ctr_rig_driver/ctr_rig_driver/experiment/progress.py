"""A dependency-free progress display for the experiment runner (stderr).

On a terminal: one line redrawn in place (at most ~10 times a second)::

    [#########...........]  45%  step  977/2163  rep 2/3  input 255 deg fwd  elapsed 0:21  remaining 0:26

Otherwise (a pipe, a log file, CI): the same facts as plain lines, one every
``every_s`` seconds (default 5 s) and at the end, so logs stay readable.
"""
from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ['Progress', 'format_duration']


def format_duration(seconds: float | None) -> str:
    """``m:ss`` (or ``h:mm:ss``); ``?`` when unknown."""
    if seconds is None or seconds != seconds or seconds < 0:
        return '?'
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f'{h}:{m:02d}:{s:02d}' if h else f'{m}:{s:02d}'


class Progress:
    """Progress of ``total`` steps in ``repetitions`` repetitions.

    Args:
        total: number of steps.
        repetitions: number of repetitions (for the display only).
        stream: where to write (default stderr).
        mode: 'auto' (bar on a TTY, lines otherwise), 'bar', 'lines' or 'off'.
        every_s: period of the plain lines.
    """

    def __init__(self, total: int, repetitions: int = 1, stream: TextIO | None = None,
                 mode: str = 'auto', every_s: float = 5.0, width: int = 24,
                 clock=time.monotonic):
        self.total = max(int(total), 1)
        self.repetitions = repetitions
        self.stream = stream if stream is not None else sys.stderr
        if mode == 'auto':
            isatty = getattr(self.stream, 'isatty', lambda: False)
            mode = 'bar' if isatty() else 'lines'
        if mode not in ('bar', 'lines', 'off'):
            raise ValueError(f"progress: mode must be auto, bar, lines or off, got {mode!r}")
        self.mode = mode
        self.every_s = every_s
        self.width = width
        self.clock = clock
        self.start = clock()
        self.done = 0
        self._last_draw = -1e9
        self._line_len = 0

    def remaining(self) -> float | None:
        """Estimated seconds left (mean time per step so far), None before the first step."""
        if self.done == 0:
            return None
        elapsed = self.clock() - self.start
        return elapsed / self.done * (self.total - self.done)

    def text(self, repetition: int | None = None, detail: str = '') -> str:
        frac = min(self.done / self.total, 1.0)
        elapsed = self.clock() - self.start
        parts = [f'{100 * frac:3.0f}%', f'step {self.done:>{len(str(self.total))}}/{self.total}']
        if repetition is not None:
            parts.append(f'rep {repetition}/{self.repetitions}')
        if detail:
            parts.append(detail)
        parts += [f'elapsed {format_duration(elapsed)}',
                  f'remaining {format_duration(self.remaining())}']
        return '  '.join(parts)

    def update(self, done: int, repetition: int | None = None, detail: str = '',
               force: bool = False) -> None:
        """Record ``done`` steps finished and redraw if it is time to."""
        self.done = done
        if self.mode == 'off':
            return
        now = self.clock()
        period = 0.1 if self.mode == 'bar' else self.every_s
        if not force and now - self._last_draw < period and done < self.total:
            return
        self._last_draw = now
        text = self.text(repetition, detail)
        if self.mode == 'bar':
            filled = int(round(self.width * min(done / self.total, 1.0)))
            line = f'[{"#" * filled}{"." * (self.width - filled)}] {text}'
            pad = max(self._line_len - len(line), 0)
            self.stream.write('\r' + line + ' ' * pad)
            self._line_len = len(line)
        else:
            self.stream.write(f'progress: {text}\n')
        self.stream.flush()

    def clear(self) -> None:
        """Erase the bar so a message can be printed on a clean line (redrawn on the next update)."""
        if self.mode == 'bar' and self._line_len:
            self.stream.write('\r' + ' ' * self._line_len + '\r')
            self.stream.flush()
            self._line_len = 0
            self._last_draw = -1e9

    def close(self, message: str = '') -> None:
        """End the display (a newline after the bar), optionally with a last line."""
        if self.mode == 'bar' and self._line_len:
            self.stream.write('\n')
        if message and self.mode != 'off':
            self.stream.write(message + '\n')
        self.stream.flush()
        self._line_len = 0
