"""Seconds per stage and progress reports: the one clock :func:`forcerig.rig`,
:func:`forcerig.force_field` and the command line time their stages with."""

from __future__ import annotations

import contextlib
import time


class StageClock:
    """Times the stages run under it and reports them to a progress callback.

    ``with clock("voxelize"): ...`` reports ``progress("voxelize", 0, 1)``, runs the block,
    adds its seconds to ``timings["voxelize"]`` and reports ``progress("voxelize", 1, 1)``.

    Parameters
    ----------
    progress : callable, optional
        ``progress(stage, done, total)``.

    Attributes
    ----------
    timings : dict of str to float
        Seconds per stage, in the order the stages first ran. A stage timed inside another
        (the fine grids' rays inside the refinement) counts for itself only: the outer
        stage's seconds exclude it.
    """

    def __init__(self, progress=None):
        self.progress = progress or (lambda stage, done, total: None)
        self.timings: dict[str, float] = {}
        self._inner: list[float] = []  # per open stage, seconds of the stages timed inside it

    @contextlib.contextmanager
    def __call__(self, stage: str, *, report: bool = True, reports_progress: bool = False):
        """Time one stage.

        Parameters
        ----------
        stage : str
            Its name, in ``timings`` and in the progress reports.
        report : bool
            Report the stage's start and end (False: only time it).
        reports_progress : bool
            The stage reports its own progress up to its end (the rays): only its start is
            reported here.
        """
        if report:
            self.progress(stage, 0, 1)
        start = time.perf_counter()
        self._inner.append(0.0)
        try:
            yield
        finally:
            elapsed = time.perf_counter() - start
            inner = self._inner.pop()
            if self._inner:
                self._inner[-1] += elapsed
            self.timings[stage] = self.timings.get(stage, 0.0) + elapsed - inner
        if report and not reports_progress:
            self.progress(stage, 1, 1)
