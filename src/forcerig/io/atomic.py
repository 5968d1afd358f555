"""Output locations: checked before any work, written atomically (a temporary file in the
target's folder, then ``os.replace``), and never one of the inputs."""

from __future__ import annotations

import contextlib
import os
import signal
import tempfile
import threading
from collections.abc import Iterable

from ..core.errors import OutputError, quote_name


def _mode_for_new_file() -> int:
    # mkstemp creates 0600 files; give the result the mode a plain open() would have.
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def folder_writable(folder: str) -> bool:
    """Whether this process may create files in ``folder`` (always true for root)."""
    return os.access(folder, os.W_OK | os.X_OK)


def _shown_folder(path: str) -> str:
    return os.path.dirname(path) or "."


def check_output(path, *, inputs: Iterable = (), suffixes: Iterable[str] | None = None,
                 what: str = "output", flag: str | None = None) -> str:
    """Refuse an output location that cannot be written, before any work is done.

    Parameters
    ----------
    path : str or os.PathLike
        Where the output is to go.
    inputs : iterable of path
        The command's input files: the output may be none of them (by any path, symlink or
        hard link to the same file).
    suffixes : iterable of str, optional
        The suffixes (lower case, with the dot) the output's format is written under.
    what : str
        What the output is, for the message (``"output"``, ``"picture"``).
    flag : str, optional
        The option that named it (``--picture``), for the message.

    Returns
    -------
    str
        ``path`` as a string.

    Raises
    ------
    OutputError
        An empty name, a missing folder (or a file where a folder should be), a folder at
        ``path``, a folder this process cannot write in, a suffix the format is not written
        under, or ``path`` is one of ``inputs``.
    """
    path = os.fspath(path)
    named = f"{what} {quote_name(path)}" + (f" ({flag})" if flag else "")
    if not path:
        raise OutputError(f"cannot write the {what}: its file name is empty")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        missing = folder
        while not os.path.exists(missing) and os.path.dirname(missing) != missing:
            missing = os.path.dirname(missing)
        if os.path.exists(missing) and not os.path.isdir(missing):
            raise OutputError(f"cannot write the {named}: {quote_name(_shown_folder(path))} is "
                              f"not a folder ({quote_name(as_given(missing, path))} is a file)")
        raise OutputError(f"cannot write the {named}: folder "
                          f"{quote_name(_shown_folder(path))} does not exist")
    if os.path.isdir(path):
        raise OutputError(f"cannot write the {named}: it is a folder; give a file name")
    if suffixes is not None:
        suffixes = tuple(suffixes)
        suffix = os.path.splitext(path)[1].lower()
        if suffix not in suffixes:
            raise OutputError(f"cannot write the {named}: it is written as "
                              f"{' or '.join(suffixes)}, not {suffix or 'a name without suffix'}")
    for source in inputs:
        if source is not None and same_file(path, os.fspath(source)):
            raise OutputError(f"cannot write the {named}: it is the input file "
                              f"{quote_name(os.fspath(source))}, which forcerig never "
                              "overwrites; give another output name")
    if not folder_writable(folder):
        raise OutputError(f"cannot write the {named}: no permission to create files in folder "
                          f"{quote_name(_shown_folder(path))}")
    return path


def as_given(absolute: str, given: str) -> str:
    """``absolute`` as the user would write it: relative when ``given`` was relative."""
    if os.path.isabs(given):
        return absolute
    try:
        return os.path.relpath(absolute)
    except ValueError:  # pragma: no cover - another drive on Windows
        return absolute


def same_file(a: str, b: str) -> bool:
    """Whether the paths ``a`` and ``b`` name one file (when one does not exist yet, whether
    they resolve to one name)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        # One of them does not exist (yet): the same only if they resolve to one name.
        return os.path.realpath(a) == os.path.realpath(b)


@contextlib.contextmanager
def _terminate_as_exit():
    """Within the block, SIGTERM raises SystemExit (status 143) so that ``finally`` and
    ``except`` blocks run; SIGTERM's default action kills the process and leaves the
    temporary file behind. Only in the main thread and only when no handler is installed."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL):
        yield
        return

    def terminate(signum, frame):
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def atomic_write(path, chunks: Iterable[bytes]) -> None:
    """Write ``chunks`` to ``path`` so that readers see the old file or the whole new one.

    Parameters
    ----------
    path : str or os.PathLike
        Destination. Its folder must exist.
    chunks : iterable of bytes
        The content; may be a generator, which is consumed while writing. If it (or the write)
        raises, or SIGINT or SIGTERM arrives, the temporary file is removed, the destination is
        left as it was, and the error propagates.

    Raises
    ------
    OutputError
        The destination folder does not exist or cannot be written in, or the destination is a
        folder.
    """
    path = check_output(path)
    folder = os.path.dirname(os.path.abspath(path))
    with _terminate_as_exit():
        try:
            fd, temp = tempfile.mkstemp(dir=folder, prefix="." + os.path.basename(path) + ".",
                                        suffix=".tmp")
        except OSError as exc:
            raise OutputError(f"cannot write {quote_name(path)}: {exc.strerror.lower()} in "
                              f"folder {quote_name(_shown_folder(path))}") from None
        try:
            with os.fdopen(fd, "wb") as handle:
                for chunk in chunks:
                    handle.write(chunk)
                handle.flush()
                os.fsync(handle.fileno())
            if os.path.exists(path):
                mode = os.stat(path).st_mode & 0o7777
            else:
                mode = _mode_for_new_file()
            os.chmod(temp, mode)
            os.replace(temp, path)
        except BaseException as exc:
            try:
                os.unlink(temp)
            except FileNotFoundError:
                pass
            if isinstance(exc, OSError) and exc.errno is not None and not isinstance(
                    exc, (FileNotFoundError, IsADirectoryError)):
                raise OutputError(f"cannot write {quote_name(path)}: "
                                  f"{(exc.strerror or str(exc)).lower()}") from exc
            raise


def atomic_write_text(path, text: str) -> None:
    """:func:`atomic_write` of one UTF-8 string."""
    atomic_write(path, [text.encode("utf-8")])
