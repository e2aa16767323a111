"""Progress of a long command (``mbd verify``, ``mbd sil``, the random campaign): a bar with the
current stage and an ETA on a terminal, plain lines otherwise, and never quiet for long.

A :class:`Progress` counts steps of known number (``total``, grown with :meth:`Progress.add`).
The command says when a stage starts (:meth:`~Progress.start`: ``"hill_4deg: SIL"``) and when a
step is done (:meth:`~Progress.done`, with the line that says what it found).

* **On a terminal** (the stream is a TTY and ``TERM`` is not ``dumb``): a tqdm bar on that
  stream, ``<stage> |#####     | 12/40 [00:03<00:07]``, redrawn every half second so its clock
  and ETA move during a long stage; finished steps' lines are printed above it only when they
  matter (``important``: a failure) or with ``verbose``. The bar is removed when the command ends.
* **Otherwise** (a pipe, a CI log, a file): one line per finished step, ``[   2.3 s] <line>``
  (seconds since the progress started); and when nothing was printed for :data:`QUIET_AFTER`
  seconds, a line saying what is still running, how far the count is and the time left at the
  rate so far: ``[  14.1 s] still: hill_4deg: SIL (5 of 18 steps, about 30 s left)``.
* **Disabled** (``--quiet``): nothing at all.

tqdm is imported only when a bar is drawn. It was chosen over rich for this: a bar with a
description and an ETA is all that is needed, and tqdm is one small pure-Python package
without dependencies (about 60 ms to import, only on a terminal).
"""
from __future__ import annotations

import io
import os
import sys
import threading
import time
from typing import Any, Callable, TextIO

__all__ = ["Progress", "QUIET_AFTER", "is_terminal"]

#: seconds without a line after which the plain form says what is still running
QUIET_AFTER = 5.0
#: seconds between redraws of the bar (its clock and ETA) and between checks for quiet
_TICK = 0.5


def is_terminal(stream: Any) -> bool:
    """True when ``stream`` is an interactive terminal a bar can be drawn on."""
    try:
        tty = bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False
    return tty and os.environ.get("TERM", "") != "dumb"


def _size(stream: Any) -> tuple[int, int]:
    """The terminal's (columns, rows); a terminal that reports none (a pseudo-terminal of size
    0 x 0, where tqdm would draw nothing) is taken as ``$COLUMNS`` x ``$LINES``, else 80 x 24."""
    try:
        size = os.get_terminal_size(stream.fileno())
        columns, rows = size.columns, size.lines
    except (AttributeError, ValueError, OSError, io.UnsupportedOperation):
        columns = rows = 0

    def env(name: str, default: int) -> int:
        try:
            value = int(os.environ.get(name, ""))
        except ValueError:
            return default
        return value if value > 0 else default
    return (columns if columns > 0 else env("COLUMNS", 80)), (rows if rows > 0 else env("LINES", 24))


def _eta(seconds: float) -> str:
    if seconds < 60:
        return f"{seconds:.0f} s"
    return f"{seconds / 60:.1f} min"


class Progress:
    """Progress of one command. ``total``: the steps expected (more can be added). ``stream``:
    where it writes (default ``sys.stderr``); ``sink``: a function that receives the plain lines
    instead (the plain form is then used). ``enabled=False``: silent. ``tty``: force the form
    (None: a bar exactly when the stream is a terminal). ``quiet_after``: seconds of silence
    after which the plain form says what is still running."""

    def __init__(self, total: int = 0, *, stream: TextIO | None = None, sink: Callable[[str], None] | None = None,
                 enabled: bool = True, tty: bool | None = None, verbose: bool = False,
                 quiet_after: float = QUIET_AFTER, unit: str = "steps") -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.sink = sink
        self.enabled = enabled
        self.verbose = verbose
        self.quiet_after = quiet_after
        self.unit = unit
        self.total = int(total)
        self.count = 0
        self.stage = ""
        self.started = time.perf_counter()
        self._last_output = self.started
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._bar: Any = None
        self._thread: threading.Thread | None = None
        self.tty = False
        if not enabled:
            return
        self.tty = (is_terminal(self.stream) if tty is None else tty) and sink is None
        if self.tty:
            from tqdm import tqdm          # only a terminal draws a bar

            columns, rows = _size(self.stream)
            self._bar = tqdm(total=int(self.total) or None, file=self.stream, leave=False, ncols=columns,
                             nrows=rows, mininterval=0, unit=f" {unit}",
                             bar_format="{desc} |{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}]")
        self._thread = threading.Thread(target=self._heartbeat, name="mbd-progress", daemon=True)
        self._thread.start()

    # ---------------------------------------------------------------- what a command says
    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.started

    def add(self, steps: int) -> None:
        """``steps`` more steps to do."""
        with self._lock:
            self.total += steps
            if self._bar is not None:
                self._bar.total = int(self.total)
                self._bar.refresh()

    def start(self, stage: str) -> None:
        """The stage now running (shown on the bar; named by the plain form's quiet line)."""
        with self._lock:
            self.stage = stage
            if self._bar is not None:
                self._bar.set_description_str(stage, refresh=True)

    def done(self, line: str, steps: int = 1, *, important: bool = False) -> None:
        """A step is done and ``line`` says what it found; ``steps``: how many it counts for."""
        with self._lock:
            self.count += steps
            if not self.enabled:
                return
            if self._bar is not None:
                self._bar.update(int(steps))
                if important or self.verbose:
                    self._bar.write(self._stamped(line), file=self.stream)
            else:
                self._emit(self._stamped(line))

    def advance(self, steps: int = 1) -> None:
        """``steps`` are done with nothing to say (the bar moves; the plain form prints nothing,
        and reports the count when it has been quiet)."""
        with self._lock:
            self.count += steps
            if self._bar is not None:
                self._bar.update(int(steps))

    def note(self, line: str) -> None:
        """A line that is always shown (above the bar on a terminal), without counting a step."""
        with self._lock:
            if not self.enabled:
                return
            if self._bar is not None:
                self._bar.write(self._stamped(line), file=self.stream)
            else:
                self._emit(self._stamped(line))

    def close(self) -> None:
        """Stop the clock and remove the bar (idempotent)."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2 * _TICK)
        with self._lock:
            if self._bar is not None:
                self._bar.close()
                self._bar = None

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---------------------------------------------------------------- the two forms
    def _stamped(self, line: str) -> str:
        return f"[{self.elapsed:6.1f} s] {line}"

    def _emit(self, text: str) -> None:
        self._last_output = time.perf_counter()
        if self.sink is not None:
            self.sink(text)
        else:
            print(text, file=self.stream, flush=True)

    def status(self) -> str:
        """What is still running, the count and the time left at the rate so far."""
        with self._lock:
            what = self.stage or "working"
            parts = []
            if self.total:
                parts.append(f"{self.count:.0f} of {self.total:.0f} {self.unit}")
                if self.count > 0 and self.total > self.count:
                    parts.append(f"about {_eta(self.elapsed * (self.total - self.count) / self.count)} left")
            return f"still: {what}" + (f" ({', '.join(parts)})" if parts else "")

    def _heartbeat(self) -> None:
        while not self._stop.wait(_TICK):
            with self._lock:
                if self._bar is not None:
                    self._bar.refresh()
                elif time.perf_counter() - self._last_output >= self.quiet_after:
                    self._emit(self._stamped(self.status()))
