"""The command line's terminal side: progress on stderr, the one-line messages, warnings,
the first run's compile notice, and the exit codes."""

from __future__ import annotations

import signal
import sys
import time
import contextlib

from ..core.errors import one_line, quote_name

EXIT_USAGE = 2
EXIT_TERMINATED = 128 + signal.SIGTERM


class TerminalProgress:
    """Progress on stderr: a bar redrawn in place on a terminal, else one line per stage.

    Stages are reported as ``(stage, done, total)``; a stage starts at ``done == 0`` (or at
    its first report) and ends at ``done >= total``. Off a terminal (a log, a pipe, a batch
    job) each stage gets one line when it starts, so a log shows what is running even while
    one stage takes long.
    """

    WIDTH = 24

    def __init__(self, enabled: bool, stream=None):
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self._stage = None
        self._started = 0.0
        self._shown = 0.0

    def __call__(self, stage: str, done: int, total: int):
        if not self.enabled:
            return
        now = time.perf_counter()
        new = stage != self._stage
        if new:
            self._stage, self._started = stage, now
            if not self.tty:
                self.stream.write(f"  {stage} ...\n")
                self.stream.flush()
        if not self.tty:
            return
        finished = done >= total
        if not (new or finished) and now - self._shown < 0.1:
            return  # redraw at most ten times a second
        self._shown = now
        share = min(done / total, 1.0) if total else 1.0
        filled = int(round(share * self.WIDTH))
        bar = "#" * filled + "-" * (self.WIDTH - filled)
        self.stream.write(f"\r  {stage:<14} [{bar}] {100 * share:5.1f}% {now - self._started:6.1f}s")
        if finished:
            self.stream.write("\n")
            self._stage = None
        self.stream.flush()

    def stage(self, name: str):
        """A block of work reported as one stage (the CLI's own: ``write``, ``picture``)."""
        @contextlib.contextmanager
        def block():
            self(name, 0, 1)
            yield
            self(name, 1, 1)

        return block()


class Terminated(BaseException):
    """SIGTERM arrived (``timeout``, a batch scheduler): unwinds like Ctrl-C, so that a file
    being written is removed rather than left behind as a temporary file."""


def on_sigterm(signum, frame):
    raise Terminated()


def flush_warnings(caught) -> None:
    seen = set()
    for w in caught:
        text = one_line(str(w.message))
        if text not in seen and not issubclass(w.category, DeprecationWarning):
            seen.add(text)
            print(f"forcerig: warning: {text}", file=sys.stderr)
    caught.clear()


def say(args, *lines):
    if not getattr(args, "quiet", False):
        for line in lines:
            print(line)


def display_name(path) -> str:
    """A file name for a summary line: as given, quoted if it holds a control character."""
    return quote_name(path)


def timing_line(timings: dict) -> str:
    parts = [f"{name} {seconds:.3f}s" for name, seconds in timings.items()]
    return f"time:      {sum(timings.values()):.3f}s ({', '.join(parts)})"
