"""Rig many models: a process pool on one machine, or a Dask cluster; resumable by a manifest.

:func:`rig_many` rigs a list of mesh files into an output folder whose names mirror the inputs'
(``walk/cat.obj`` becomes ``OUT/walk/cat.glb``), each exactly as ``forcerig rig`` would
(same options, same bytes). Every model runs in a worker process of its own pool:

- a model that fails (a bad file, or a bug) is recorded with its error and the batch goes on;
- a model that runs past ``timeout`` seconds has its worker process killed (and replaced), so a
  stuck model really stops; it is recorded as ``timeout``;
- a worker that dies (a crash in native code) fails only the model it was running.

Each finished model appends one JSON line to ``OUT/manifest.jsonl`` (flushed at once), with
the input, the SHA-256 of its bytes, a hash of the options and format, the status, the joint
count, the seconds and the error. A later run over the same folder skips every model whose last
record is ``ok`` with the same input and options hashes and whose output still exists, so an
interrupted batch resumes where it stopped and a finished one does nothing.

With ``dask`` (an address, ``"local"``, or a ``distributed.Client``) the same tasks run on a
Dask cluster: a worker that dies mid-model has the model retried on another worker by the
scheduler; the manifest is written by this process only, once per model. The input files and
the output folder must be visible to the workers at the same paths (one machine, or a shared
file system). Dask is the optional extra ``forcerig[dask]``.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import hashlib
import json
import multiprocessing
import os
import time
import uuid
import warnings
from collections.abc import Iterable, Iterator

from .core.defaults import DEFAULT_FORMAT
from .core.errors import ForcerigError, InputError, MissingDependencyError, OptionError
from .core.jsonable import options_to_dict

__all__ = [
    "MANIFEST_NAME",
    "BatchResult",
    "BatchRun",
    "default_jobs",
    "find_meshes",
    "input_hash",
    "options_hash",
    "read_manifest",
    "rig_many",
]

#: The manifest's file name inside the output folder.
MANIFEST_NAME = "manifest.jsonl"

#: Statuses written to the manifest; ``skipped`` is only ever yielded, never written.
STATUSES = ("ok", "failed", "timeout")


@dataclasses.dataclass(frozen=True)
class BatchResult:
    """What became of one input.

    Attributes
    ----------
    input : str
        The input path as given.
    output : str
        The output path (written when ``status`` is ``ok`` or ``skipped``).
    status : {"ok", "failed", "timeout", "skipped"}
        ``skipped``: rigged by an earlier run with the same input and options.
    joints : int or None
        Joints of the rig (``None`` when it failed).
    seconds : float
        Seconds the worker spent on it (0 when skipped).
    error : str or None
        One line: why it failed.
    input_sha256 : str or None
        SHA-256 of the input file's bytes (``None`` if it cannot be read).
    options_sha256 : str
        Hash of the options, the format and forcerig's version.
    warnings : tuple of str
        Warnings the pipeline gave for this model.
    """

    input: str
    output: str
    status: str
    joints: int | None
    seconds: float
    error: str | None
    input_sha256: str | None
    options_sha256: str
    warnings: tuple = ()

    @property
    def ok(self) -> bool:
        """Rigged, now or by an earlier run."""
        return self.status in ("ok", "skipped")


def default_jobs() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def find_meshes(folder, *, exclude=None) -> list[str]:
    """Every mesh file under ``folder``, recursively, sorted; hidden files and folders skipped.

    Parameters
    ----------
    folder : str or os.PathLike
    exclude : str or os.PathLike, optional
        A folder whose files are left out (the batch's output folder, when it is inside
        ``folder``: its ``.glb`` files are not new inputs).

    Returns
    -------
    list of str
        Paths (``folder`` joined with the relative path) with a suffix forcerig reads.

    Raises
    ------
    InputError
        ``folder`` is not a folder.
    """
    from .io.model import SUPPORTED_SUFFIXES

    folder = os.fspath(folder)
    if not os.path.isdir(folder):
        raise InputError("no such folder" if not os.path.exists(folder) else "not a folder",
                         folder)
    skip = os.path.realpath(exclude) if exclude is not None else None
    found = []
    for current, folders, files in os.walk(folder):
        if skip is not None and os.path.realpath(current) == skip:
            folders[:] = []
            continue
        folders[:] = sorted(f for f in folders if not f.startswith("."))
        for name in files:
            if not name.startswith(".") and name.lower().endswith(SUPPORTED_SUFFIXES):
                found.append(os.path.join(current, name))
    return sorted(found, key=lambda p: os.path.relpath(p, folder).split(os.sep))


def input_hash(path) -> str | None:
    """SHA-256 of a file's bytes, or ``None`` if it cannot be read."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as handle:
            while block := handle.read(1 << 20):
                digest.update(block)
    except OSError:
        return None
    return digest.hexdigest()


def options_hash(options, format: str, *, allow_single_joint: bool = False) -> str:
    """SHA-256 of every pipeline option, the output format and forcerig's version.

    Parameters
    ----------
    options : RigOptions
    format : str
    allow_single_joint : bool
        Whether one-joint rigs are written (counted only when set, so that the hashes of
        batches that refuse them stay as they were).
    """
    from . import __version__

    settings = {"options": options_to_dict(options), "format": format,
                "forcerig": __version__}
    if allow_single_joint:
        settings["allow_single_joint"] = True
    text = json.dumps(settings, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def read_manifest(out_dir) -> dict[str, dict]:
    """The last record per input of ``out_dir/manifest.jsonl`` (keys: the inputs as recorded).

    A line that is not a JSON object (a run killed while writing it) is ignored.
    """
    path = os.path.join(os.fspath(out_dir), MANIFEST_NAME)
    records = {}
    try:
        with open(path, encoding="utf-8") as handle:
            for line in handle:
                try:
                    record = json.loads(line)
                except ValueError:
                    continue
                if isinstance(record, dict) and isinstance(record.get("input"), str):
                    records[record["input"]] = record
    except FileNotFoundError:
        pass
    return records


# ---------------------------------------------------------------------------------------------
# The work of one model, in a worker process


def _rig_task(task: dict) -> dict:
    """Rig one model and write it atomically; never raises for a model's own failure."""
    clock = time.perf_counter()
    caught = []
    try:
        from .export import write
        from .pipeline import rig

        os.makedirs(os.path.dirname(task["output"]) or ".", exist_ok=True)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = rig(task["input"], options=task["options"],
                         allow_single_joint=task.get("allow_single_joint", False))
            write(result, task["output"], format=task["format"])
        outcome = {"status": "ok", "joints": int(result.skeleton.n_joints), "error": None}
    except ForcerigError as error:
        outcome = {"status": "failed", "joints": None, "error": _one_line(str(error))}
    except OSError as error:  # a full disk, a folder one may not write into
        outcome = {"status": "failed", "joints": None, "error": _one_line(
            f"cannot write {error.filename or task['output']}: {error.strerror or error}")}
    except Exception as error:  # a bug in forcerig: recorded, and the batch goes on
        outcome = {"status": "failed", "joints": None,
                   "error": _one_line(f"internal error {type(error).__name__}: {error} "
                                      f"(please report it)")}
    outcome["seconds"] = time.perf_counter() - clock
    outcome["warnings"] = sorted({str(w.message) for w in caught
                                  if not issubclass(w.category, DeprecationWarning)})
    return outcome


def recorded_seconds(seconds: float) -> float:
    """A model's seconds as the manifest records them (to 0.1 ms), so that the line printed for
    it rounds the same number the manifest holds."""
    return round(float(seconds), 4)


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _outcome_of(future, timeout: float | None) -> dict:
    """The outcome of a task run in a pebble pool, turning timeouts and deaths into records."""
    from pebble import ProcessExpired

    try:
        return future.result()
    except concurrent.futures.TimeoutError:
        return {"status": "timeout", "joints": None, "seconds": float(timeout),
                "error": f"took over {timeout:g} s: stopped (see --timeout)", "warnings": []}
    except ProcessExpired as error:
        return {"status": "failed", "joints": None, "seconds": 0.0, "warnings": [],
                "error": f"the worker process died (exit code {error.exitcode}) while "
                         f"rigging this model"}
    except Exception as error:  # e.g. a result that cannot be sent back
        return {"status": "failed", "joints": None, "seconds": 0.0, "warnings": [],
                "error": _one_line(f"internal error {type(error).__name__}: {error}")}


def _remove_partial(output: str) -> None:
    """Remove the temporary file of an atomic write that a killed worker left behind."""
    import glob

    folder, name = os.path.split(output)
    for temp in glob.glob(os.path.join(glob.escape(folder or "."),
                                       "." + glob.escape(name) + ".*.tmp")):
        try:
            os.unlink(temp)
        except OSError:
            pass


def _process_pool(jobs: int):
    from pebble import ProcessPool

    # spawn: a clean interpreter per worker (no forked numba, Embree or thread state); each
    # loads forcerig's compiled kernels from numba's cache once.
    # Each worker casts its rays on its share of the cores: jobs workers that each thread over
    # every core would only take turns.
    share = max(1, (os.cpu_count() or 1) // jobs)
    return ProcessPool(max_workers=jobs, context=multiprocessing.get_context("spawn"),
                       initializer=_share_cores, initargs=(share,))


def _share_cores(threads: int) -> None:
    """Pool initialiser: cap this worker's ray threads (read when forcerig.field.force is first
    imported, which a worker does in its first task)."""
    from .core.defaults import THREADS_VARIABLE

    os.environ.setdefault(THREADS_VARIABLE, str(threads))


_CHILD_POOL = None


def _dask_task(task: dict, timeout: float | None) -> dict:
    """A model on a Dask worker: in a child process when there is a time limit to enforce."""
    global _CHILD_POOL

    if timeout is None:
        return _rig_task(task)
    if multiprocessing.current_process().daemon:
        return {"status": "failed", "joints": None, "seconds": 0.0, "warnings": [],
                "error": "a time limit needs Dask workers that may start processes: start "
                         "them with DASK_DISTRIBUTED__WORKER__DAEMON=False, or give no timeout"}
    if _CHILD_POOL is None or not _CHILD_POOL.active:
        _CHILD_POOL = _process_pool(1)
    return _outcome_of(_CHILD_POOL.schedule(_rig_task, args=(task,), timeout=timeout), timeout)


# ---------------------------------------------------------------------------------------------
# The batch


class BatchRun:
    """A batch about to run: iterate over it for one :class:`BatchResult` per input, as each
    finishes (skipped ones first). ``len()`` is the number of inputs.

    Attributes
    ----------
    inputs : tuple of str
    outputs : tuple of str
    manifest : str
        The manifest's path.
    """

    def __init__(self, inputs, outputs, names, hashes, opts_hash, options, format, out_dir,
                 jobs, timeout, dask, done, allow_single_joint=False):
        self.inputs = tuple(inputs)
        self.outputs = tuple(outputs)
        self._names = names
        self._hashes = hashes
        self._options_hash = opts_hash
        self._options = options
        self._format = format
        self._allow_single_joint = allow_single_joint
        self._jobs = jobs
        self._timeout = timeout
        self._dask = dask
        self._done = done
        self.out_dir = out_dir
        self.manifest = os.path.join(out_dir, MANIFEST_NAME)
        self._started = False
        self._real_inputs = None

    def __len__(self) -> int:
        return len(self.inputs)

    @property
    def n_skipped(self) -> int:
        """Inputs an earlier run rigged with the same bytes and options."""
        return sum(1 for done in self._done if done)

    def __iter__(self) -> Iterator[BatchResult]:
        if self._started:
            raise RuntimeError("a BatchRun runs once; call rig_many again to run again")
        self._started = True
        return self._run()

    def _result(self, i: int, outcome: dict) -> BatchResult:
        return BatchResult(
            input=self.inputs[i], output=self.outputs[i], status=outcome["status"],
            joints=outcome.get("joints"), seconds=float(outcome.get("seconds", 0.0)),
            error=outcome.get("error"), input_sha256=self._hashes[i],
            options_sha256=self._options_hash, warnings=tuple(outcome.get("warnings", ())),
        )

    def _record(self, handle, i: int, result: BatchResult) -> None:
        record = {
            "input": self._names[i],
            "output": os.path.relpath(result.output, self.out_dir).replace(os.sep, "/"),
            "input_sha256": result.input_sha256,
            "options_sha256": result.options_sha256,
            "status": result.status,
            "joints": result.joints,
            "seconds": recorded_seconds(result.seconds),
            "error": result.error,
            "warnings": list(result.warnings),
        }
        handle.write(json.dumps(record) + "\n")
        handle.flush()
        os.fsync(handle.fileno())

    def _run(self) -> Iterator[BatchResult]:
        todo = []
        for i, done in enumerate(self._done):
            if done:
                yield self._result(i, {"status": "skipped", "joints": done["joints"],
                                       "seconds": 0.0, "error": None,
                                       "warnings": done.get("warnings", [])})
            else:
                todo.append(i)
        if not todo:
            return
        tasks = {i: {"input": self.inputs[i], "output": self.outputs[i],
                     "options": self._options, "format": self._format,
                     "allow_single_joint": self._allow_single_joint} for i in todo}
        blocked = {i: self._blocked(i) for i in todo}
        runnable = [i for i in todo if not blocked[i]]
        outcomes, close = iter(()), None
        if runnable and self._dask is not None:
            # Connect to the cluster before writing anything: an unreachable scheduler is an
            # error of the whole batch, not of its models.
            distributed, client, close = self._connect()
            outcomes = self._run_dask(distributed, client, tasks, runnable)
        elif runnable:
            outcomes = self._run_local(tasks, runnable)
        try:
            with open(self.manifest, "a", encoding="utf-8") as handle:
                for i in [i for i in todo if blocked[i]]:
                    result = self._result(i, {"status": "failed", "error": blocked[i]})
                    self._record(handle, i, result)
                    yield result
                for i, outcome in outcomes:
                    if outcome["status"] != "ok":
                        _remove_partial(self.outputs[i])
                    result = self._result(i, outcome)
                    self._record(handle, i, result)
                    yield result
        finally:
            if hasattr(outcomes, "close"):
                outcomes.close()
            if close is not None:
                close()

    def _blocked(self, i: int) -> str | None:
        """Why model ``i`` may not be written at all (before any work)."""
        if self._real_inputs is None:
            self._real_inputs = {os.path.realpath(source) for source in self.inputs}
        if os.path.realpath(self.outputs[i]) in self._real_inputs:
            return (f"{self.outputs[i]}: the output would overwrite an input; choose another "
                    "output folder")
        if self._hashes[i] is None:
            from .io.model import load

            try:
                load(self.inputs[i])  # names the problem: no such file, a folder, ...
            except ForcerigError as error:
                return _one_line(str(error))
            return f"{self.inputs[i]}: cannot read the file"
        return None

    def _run_local(self, tasks, order):
        jobs = max(1, min(self._jobs, len(order)))
        pool = _process_pool(jobs)
        try:
            futures = {pool.schedule(_rig_task, args=(tasks[i],), timeout=self._timeout): i
                       for i in order}
            for future in concurrent.futures.as_completed(futures):
                yield futures[future], _outcome_of(future, self._timeout)
        finally:
            pool.stop()
            pool.join()

    def _connect(self):
        distributed = _import_distributed()
        return (distributed,) + _dask_client(distributed, self._dask, self._jobs)

    def _run_dask(self, distributed, client, tasks, order):
        futures = {}
        try:
            for i in order:
                # A fresh key per submission: Dask would hand back a cached result for a key it
                # still holds (an earlier batch's, under other options or a time limit).
                key = f"forcerig-rig-{i}-{uuid.uuid4().hex}"
                futures[client.submit(_dask_task, tasks[i], self._timeout, key=key,
                                      pure=False)] = i
            for future in distributed.as_completed(futures):
                i = futures[future]
                try:
                    outcome = future.result()
                except distributed.KilledWorker as error:
                    outcome = {"status": "failed", "joints": None, "seconds": 0.0,
                               "warnings": [], "error": _one_line(
                                   f"Dask workers kept dying on this model ({error})")}
                except Exception as error:
                    outcome = {"status": "failed", "joints": None, "seconds": 0.0,
                               "warnings": [], "error": _one_line(
                                   f"Dask error {type(error).__name__}: {error}")}
                future.release()
                yield i, outcome
        finally:
            for future in futures:
                future.release()  # an interrupted batch leaves nothing queued on the cluster


def _import_distributed():
    """``dask.distributed``, the one place forcerig imports it."""
    try:
        import distributed
    except ImportError:
        raise MissingDependencyError(
            "--dask needs Dask's distributed scheduler: pip install 'forcerig[dask]'"
        ) from None
    return distributed


def _dask_client(distributed, dask, jobs):
    """A client for ``dask`` (address, ``"local"`` or a Client) and how to let it go."""
    if isinstance(dask, distributed.Client):
        return dask, lambda: None
    if dask == "local":
        import dask as dask_module

        # Workers that may start processes: the time limit runs each model in a child. The
        # nanny reads the setting whenever it (re)starts a worker, so it stays set throughout.
        setting = dask_module.config.set({"distributed.worker.daemon": False})
        cluster = distributed.LocalCluster(n_workers=jobs, threads_per_worker=1,
                                           processes=True, dashboard_address=None)
        client = distributed.Client(cluster)

        def close():
            client.close()
            cluster.close()
            setting.__exit__(None, None, None)

        return client, close
    try:
        client = distributed.Client(dask, timeout=10)
    except (OSError, TimeoutError, ValueError) as error:
        raise OptionError(f"cannot reach the Dask scheduler at {dask!r}: {error}") from None
    return client, client.close


def _output_names(paths: list[str], root: str, suffix: str) -> list[str]:
    """Relative output names mirroring the inputs; two inputs that would meet (``a.obj``,
    ``a.ply``) keep their whole names (``a.obj.glb``, ``a.ply.glb``)."""
    relative = [os.path.relpath(p, root) for p in paths]
    plain = [os.path.splitext(r)[0] + suffix for r in relative]
    counts = {}
    for name in plain:
        counts[os.path.normcase(name)] = counts.get(os.path.normcase(name), 0) + 1
    return [name if counts[os.path.normcase(name)] == 1 else r + suffix
            for name, r in zip(plain, relative)]


def rig_many(paths: Iterable, out_dir, *, format: str = DEFAULT_FORMAT, jobs: int | None = None,
             timeout: float | None = None, dask=None, root=None, resume: bool = True,
             allow_single_joint: bool = False, options=None, **overrides) -> BatchRun:
    """Rig many mesh files into ``out_dir``, in parallel, recording each in a manifest.

    Parameters
    ----------
    paths : iterable of str or os.PathLike
        Mesh files (see :func:`find_meshes` for every mesh under a folder).
    out_dir : str or os.PathLike
        Output folder (created if missing). Outputs mirror the inputs' paths relative to
        ``root`` with the format's suffix; ``out_dir/manifest.jsonl`` records every model.
    format : {"glb", "json", "rignet", "fbx"}
        Output format for every model (``fbx`` needs Blender, see :mod:`forcerig.export.fbx`).
    jobs : int, optional
        Worker processes (default: the number of cores); with ``dask="local"``, Dask workers.
    timeout : float, optional
        Seconds a model may take before its worker is killed and it is recorded as
        ``timeout`` (default: no limit).
    dask : str or distributed.Client, optional
        Run on a Dask cluster: a scheduler address, ``"local"`` for a local cluster of
        ``jobs`` workers, or a client. Needs ``forcerig[dask]``.
    root : str or os.PathLike, optional
        The folder output names are relative to (default: the inputs' common folder).
    resume : bool
        Skip models that an earlier run recorded as ``ok`` with the same input bytes and
        options, and whose output still exists.
    allow_single_joint : bool
        Write rigs of one joint (no bone) too; by default such a model is recorded as
        ``failed`` with :class:`~forcerig.core.errors.UnusableRigError`'s message, as
        :func:`forcerig.rig` raises it.
    options : RigOptions, optional
    **overrides
        Pipeline options, as for :func:`forcerig.rig`.

    Returns
    -------
    BatchRun
        Iterate over it for one :class:`BatchResult` per input, as each finishes; nothing runs
        until then.

    Raises
    ------
    OptionError
        A bad option, ``jobs`` or ``timeout`` under 1 / not positive, an input given twice.
    MissingDependencyError
        ``format="fbx"`` without Blender, ``dask`` without ``distributed``.

    Notes
    -----
    Workers are started by ``multiprocessing``'s *spawn* method, which imports the calling
    script again in each worker: a script that calls ``rig_many`` at its top level must do so
    under ``if __name__ == "__main__":``, as for any process pool.

    Examples
    --------
    >>> for result in forcerig.rig_many(forcerig.batch.find_meshes("meshes"), "rigs"):
    ...     print(result.status, result.input, result.joints)
    """
    from .export import FORMATS, format_for
    from .pipeline import make_options

    options = make_options(options, **overrides)
    format = format_for("", format)
    if jobs is None:
        jobs = default_jobs()
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise OptionError(f"jobs must be a whole number of at least 1, got {jobs!r}")
    if timeout is not None:
        if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not timeout > 0:
            raise OptionError(f"timeout must be a positive number of seconds, got {timeout!r}")
        timeout = float(timeout)
    if dask is not None:
        _import_distributed()
    if format == "fbx":
        from .export.fbx import find_blender

        find_blender()
    paths = [os.fspath(p) for p in paths]
    seen = set()
    for path in paths:
        key = os.path.realpath(path)
        if key in seen:
            raise OptionError(f"{path!r} is given twice")
        seen.add(key)
    out_dir = os.fspath(out_dir)
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise OptionError(f"cannot write into {out_dir!r}: it is not a folder")
    try:
        os.makedirs(out_dir, exist_ok=True)
    except OSError as error:
        raise OptionError(f"cannot create the output folder {out_dir!r}: "
                          f"{error.strerror or error}") from None
    if root is None:
        folders = [os.path.dirname(os.path.abspath(p)) for p in paths]
        root = os.path.commonpath(folders) if folders else os.getcwd()
    root = os.fspath(root)
    names = [os.path.relpath(os.path.abspath(p), os.path.abspath(root)).replace(os.sep, "/")
             for p in paths]
    if any(name.startswith("../") or name == ".." for name in names):
        raise OptionError(f"every input must be inside root {root!r}")
    outputs = [os.path.join(out_dir, name)
               for name in _output_names([os.path.abspath(p) for p in paths],
                                         os.path.abspath(root), FORMATS[format])]
    hashes = [input_hash(p) for p in paths]
    opts_hash = options_hash(options, format, allow_single_joint=allow_single_joint)
    previous = read_manifest(out_dir) if resume else {}
    done = []
    for name, digest, output in zip(names, hashes, outputs):
        record = previous.get(name)
        unchanged = (record is not None and record.get("status") == "ok" and digest is not None
                     and record.get("input_sha256") == digest
                     and record.get("options_sha256") == opts_hash and os.path.isfile(output))
        done.append(record if unchanged else None)
    return BatchRun(paths, outputs, names, hashes, opts_hash, options, format, out_dir, jobs,
                    timeout, dask, done, allow_single_joint=allow_single_joint)


# ---------------------------------------------------------------------------------------------
# What the command line shows


def _about(source: str, text: str) -> str:
    """``text`` prefixed by ``source:`` unless it already names it so."""
    return text if text.startswith(source + ":") else f"{source}: {text}"


def report(run: BatchRun, *, quiet: bool = False, out=None, err=None) -> dict[str, int]:
    """Run ``run``, showing progress: a bar with an ETA on a terminal, else one line a model.

    Parameters
    ----------
    run : BatchRun
    quiet : bool
        Show only the models that failed.
    out, err : text streams, optional
        Where the lines and the bar go (default: ``sys.stdout`` and ``sys.stderr``); the bar
        is drawn only when ``err`` is a terminal.

    Returns
    -------
    dict of str to int
        How many models ended in each status (``ok``, ``failed``, ``timeout``, ``skipped``).
    """
    import sys

    out = out or sys.stdout
    err = err or sys.stderr
    counts = {"ok": 0, "failed": 0, "timeout": 0, "skipped": 0}
    bar = None
    if not quiet and err.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(run) - run.n_skipped, file=err, unit="model", desc="rigging",
                   dynamic_ncols=True)
    clock = time.perf_counter()

    def say(line):
        if bar is not None:
            bar.write(line, file=out)
        else:
            print(line, file=out, flush=True)

    try:
        for result in run:
            counts[result.status] += 1
            if result.status == "skipped":
                if not quiet and bar is None:
                    say(f"skipped  {result.input} (done, unchanged)")
                continue
            if bar is not None:
                bar.update(1)
            if result.status == "ok":
                if bar is None and not quiet:
                    say(f"ok       {result.input} -> {result.output}: {result.joints} joints, "
                        f"{recorded_seconds(result.seconds):.2f} s")
                if not quiet:
                    for text in result.warnings:
                        say(f"warning  {_about(result.input, text)}")
            else:
                say(f"{result.status:<8} {_about(result.input, result.error or '')}")
    finally:
        if bar is not None:
            bar.close()
    if not quiet:
        print(f"batch:    {counts['ok']} rigged, {counts['failed']} failed, "
              f"{counts['timeout']} timed out, {counts['skipped']} skipped (done before) in "
              f"{time.perf_counter() - clock:.1f} s; manifest {run.manifest}", file=out,
              flush=True)
    return counts
