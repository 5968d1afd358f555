"""A first run: mistakes are found before any kernel compiles, and (with the kernels built
ahead of time) a whole rig compiles nothing.

Each case runs the command line in a fresh process with an empty ``NUMBA_CACHE_DIR``: what
numba compiled is what that folder holds afterwards, and whether the process imported numba
at all says whether anything was compiled or loaded from a cache."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

import forcerig
from bad_inputs import cube_obj_text
from forcerig.core import compiled
from forcerig.data import DEMO_MODEL

_RUN = textwrap.dedent("""
    import json, os, sys
    refused = sys.argv[1]
    opens = os.open

    # The readers open a file by os.open (forcerig.io.formats.open_regular): refusing it
    # there stands for a file without read permission, which root could read anyway.
    def refuse(name, *args, **kwargs):
        if os.fspath(name) == refused:
            raise PermissionError(13, "Permission denied", os.fspath(name))
        return opens(name, *args, **kwargs)

    os.open = refuse
    from forcerig.cli import main
    status = main(sys.argv[2:])
    print(json.dumps({"status": status, "numba": "numba" in sys.modules}))
""")


def _first_run(tmp_path, arguments, *, refused="", jit=True):
    """``forcerig ARGUMENTS`` in a fresh process with empty caches (``FORCERIG_JIT=1``: every
    kernel would compile with numba's JIT); returns (status, numba imported, stderr lines,
    the files numba cached)."""
    cache = tmp_path / "numba-cache"
    # This checkout's forcerig, whatever the working folder (PYTHONPATH=src is relative).
    source = os.path.dirname(os.path.dirname(os.path.abspath(forcerig.__file__)))
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), XDG_CACHE_HOME=str(tmp_path / "xdg"),
               PYTHONPATH=os.pathsep.join([source, os.environ.get("PYTHONPATH", "")]))
    env.pop("FORCERIG_RECORD_KERNELS", None)
    env.pop("FORCERIG_JIT", None)
    if jit:
        env["FORCERIG_JIT"] = "1"
    done = subprocess.run([sys.executable, "-c", _RUN, refused, *arguments], env=env,
                          capture_output=True, text=True, cwd=tmp_path)
    assert done.stdout, done.stderr
    outcome = json.loads(done.stdout.splitlines()[-1])
    cached = sorted(name for _, _, files in os.walk(cache) for name in files)
    return outcome["status"], outcome["numba"], done.stderr.splitlines(), cached


def test_an_unreadable_input_is_refused_before_any_kernel_compiles(tmp_path):
    mesh = tmp_path / "locked.obj"
    mesh.write_text(cube_obj_text())
    status, numba, err, cached = _first_run(
        tmp_path, ["rig", str(mesh), "-o", str(tmp_path / "out.glb")], refused=str(mesh))
    assert status == 2
    assert len(err) == 1 and "locked.obj: cannot be read: permission denied" in err[0], err
    assert not numba and cached == []
    assert not (tmp_path / "out.glb").exists()


@pytest.mark.parametrize("arguments, message", [
    (["--voxel-size", "0"], "voxel"),
    (["-o", "no/such/folder/out.glb"], "no/such/folder"),
    (["-o", "out.obj"], "cannot tell the format"),
])
def test_a_bad_option_or_output_is_refused_before_any_kernel_compiles(tmp_path, arguments,
                                                                      message):
    mesh = tmp_path / "cube.obj"
    mesh.write_text(cube_obj_text())
    status, numba, err, cached = _first_run(tmp_path, ["rig", str(mesh), *arguments])
    assert status == 2
    assert len(err) == 1 and message in err[0], err
    assert not numba and cached == []


def test_a_broken_mesh_is_refused_after_compiling_only_the_reader(tmp_path):
    mesh = tmp_path / "broken.obj"
    mesh.write_text(cube_obj_text() + "f 1 2 99\n")  # a face corner with no vertex
    status, _, err, cached = _first_run(tmp_path, ["rig", str(mesh)])
    assert status == 2
    assert len(err) == 1 and "broken.obj" in err[0], err
    assert all(name.startswith("objtext.") for name in cached), cached


@pytest.mark.skipif(not compiled.ahead_of_time(),
                    reason="the kernels are not built ahead of time here (a plain checkout, "
                           "or sources edited since the build)")
def test_a_first_rig_on_kernels_built_ahead_of_time_compiles_nothing(tmp_path):
    status, numba, err, cached = _first_run(
        tmp_path, ["rig", DEMO_MODEL, "-q", "-o", str(tmp_path / "wolf.glb")], jit=False)
    assert status == 0, err
    assert not numba and cached == []
    assert (tmp_path / "wolf.glb").stat().st_size > 0
