"""A kill leaves no trace (issue 22): on Linux an output is written to an unnamed file
(``O_TMPFILE``) linked into place when complete, so even SIGKILL leaves nothing; where that
cannot be done, a temporary file of forcerig's naming is renamed into place, and the next write
into the folder removes those whose writer is gone. Both paths are tested, with real kills."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import pytest

from forcerig.io import atomic

LINUX_UNNAMED = sys.platform.startswith("linux") and hasattr(os, "O_TMPFILE")


def _listing_while_writing(path, chunks=3):
    """The folder's names seen between the chunks of an atomic write of ``path``."""
    seen = []

    def generate():
        for i in range(chunks):
            yield bytes([65 + i]) * 1000
            seen.append(sorted(os.listdir(os.path.dirname(path))))
    atomic.atomic_write(path, generate())
    return seen


@pytest.mark.skipif(not LINUX_UNNAMED, reason="O_TMPFILE is Linux's")
def test_linux_writes_an_unnamed_file_then_links_it(tmp_path):
    path = tmp_path / "out.glb"
    seen = _listing_while_writing(str(path))
    assert seen == [[], [], []]  # no name at all until complete
    assert path.read_bytes() == b"A" * 1000 + b"B" * 1000 + b"C" * 1000
    mask = os.umask(0)
    os.umask(mask)
    assert os.stat(path).st_mode & 0o777 == 0o666 & ~mask


@pytest.mark.skipif(not LINUX_UNNAMED, reason="O_TMPFILE is Linux's")
def test_linux_replaces_an_older_file_keeping_its_mode(tmp_path):
    path = tmp_path / "out.glb"
    path.write_bytes(b"old")
    os.chmod(path, 0o640)
    seen = _listing_while_writing(str(path))
    assert seen == [["out.glb"]] * 3
    assert path.read_bytes()[:3] == b"AAA" and os.stat(path).st_mode & 0o777 == 0o640
    assert sorted(os.listdir(tmp_path)) == ["out.glb"]


def test_elsewhere_a_named_temporary_is_renamed(tmp_path, monkeypatch):
    monkeypatch.setattr(atomic, "_unnamed_file", lambda folder: None)  # no O_TMPFILE
    path = tmp_path / "out.glb"
    seen = _listing_while_writing(str(path))
    prefix = f".out.glb.forcerig-{os.getpid()}-"
    assert all(len(names) == 1 and names[0].startswith(prefix) and names[0].endswith(".tmp")
               for names in seen), seen
    assert sorted(os.listdir(tmp_path)) == ["out.glb"]


_KILLED_WRITER = textwrap.dedent("""
    import os, sys, time
    from forcerig.io import atomic
    if sys.argv[2] == "named":
        atomic._unnamed_file = lambda folder: None
    def chunks():
        yield b"x" * 4096
        print("writing", flush=True)
        time.sleep(60)
        yield b"y"
    atomic.atomic_write(sys.argv[1], chunks())
""")


def _killed_while_writing(path, how):
    """Start a writer of ``path``, SIGKILL it in the middle of the write; its pid."""
    env = dict(os.environ)
    src = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    process = subprocess.Popen([sys.executable, "-c", _KILLED_WRITER, str(path), how],
                               stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert process.stdout.readline().strip() == "writing"
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait(30)
        process.stdout.close()
    return process.pid


@pytest.mark.skipif(not LINUX_UNNAMED, reason="O_TMPFILE is Linux's")
def test_sigkill_on_linux_leaves_nothing(tmp_path):
    _killed_while_writing(tmp_path / "out.glb", "unnamed")
    assert os.listdir(tmp_path) == []


def test_sigkill_elsewhere_leaves_a_file_the_next_run_removes(tmp_path):
    pid = _killed_while_writing(tmp_path / "out.glb", "named")
    left = os.listdir(tmp_path)
    assert len(left) == 1 and left[0].startswith(f".out.glb.forcerig-{pid}-"), left
    # Files that are not a dead writer's of forcerig's naming stay: another program's, and
    # one of a writer still running (this process).
    others = [".out.glb.abc123.tmp", f".b.glb.forcerig-{os.getpid()}-abc.tmp", "notes.txt"]
    for name in others:
        (tmp_path / name).write_text("keep")
    atomic.atomic_write_text(tmp_path / "other.json", "{}")
    assert sorted(os.listdir(tmp_path)) == sorted(others + ["other.json"])
