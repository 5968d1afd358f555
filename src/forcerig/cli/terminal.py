"""The command line's terminal side: progress on stderr, the one-line messages, warnings,
the first run's compile notice, and the exit codes."""

from __future__ import annotations

import signal
import sys
import time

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
        import contextlib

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
    from ..core.errors import one_line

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
    from ..core.errors import quote_name

    return quote_name(path)


def timing_line(timings: dict) -> str:
    parts = [f"{name} {seconds:.3f}s" for name, seconds in timings.items()]
    return f"time:      {sum(timings.values()):.3f}s ({', '.join(parts)})"


def first_run_notice(args, progress=None, options=None, until: str = "bind") -> None:
    """numba compiles forcerig's kernels once; say so, and compile them as a stage of its own.

    With ``progress`` and ``options``, the kernels are compiled by running the stages up to
    ``until`` (``field``, ``skeleton`` or ``bind``) on a small capsule, each reported as
    ``compile: STAGE``, so that the half minute of compiling shows progress instead of
    silence. The rig itself is not affected.
    """
    from ..core import compiled
    from ..core.defaults import DEFAULT_BACKEND
    from ..field.rays import resolve_backend

    skip = ()
    if resolve_backend(getattr(args, "backend", DEFAULT_BACKEND)) != "octree":
        skip += ("octree",)
    else:
        skip += ("embree",)
    if not getattr(args, "picture", None) and args.command != "demo":
        skip += ("render",)
    if getattr(args, "quiet", False) or compiled.cache_is_warm(skip):
        return
    print("forcerig: first run: compiling forcerig's numba kernels once (up to half a minute); "
          "later runs load them from the cache", file=sys.stderr)
    if progress is not None and options is not None:
        _compile_kernels(options, progress, until)


def _compile_kernels(options, progress, until: str) -> None:
    import dataclasses

    import trimesh

    from ..core.errors import ForcerigError
    from ..pipeline import field_with, rig, skeleton_with

    def report(stage, done, total):
        progress(f"compile: {stage}", done, total)

    capsule = trimesh.creation.capsule(height=1.0, radius=0.3, count=[8, 8])
    small = dataclasses.replace(options, voxel_size=1.0 / 16.0)
    try:
        if until == "bind":
            rig(capsule, options=small, progress=report, allow_single_joint=True)
        elif until == "skeleton":
            skeleton_with(capsule, small, report)
        else:
            field_with(capsule, small, report)
    except ForcerigError:
        pass  # the real run reports its own errors; this one only compiles
