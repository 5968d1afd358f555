"""FBX binary, written through Blender: our skinned glTF in, Blender's FBX exporter out.

forcerig has no FBX writer of its own (FBX is a closed format whose reference reader is
Autodesk's SDK; Blender's exporter is the well-kept open one). :func:`write_fbx` writes the
rig's ``.glb`` to a temporary folder, runs ``blender_fbx.py`` (shipped beside this module) in a
Blender subprocess, which imports the glTF and exports the armature, the skinned mesh with one
vertex group per joint, and the demo animation baked, without leaf bones; then moves the FBX
into place atomically.

Blender is found, in this order (:func:`find_blender`):

1. ``FORCERIG_BLENDER``: a ``blender`` executable, or a Python that can ``import bpy``
   (``pip install bpy`` in a Python 3.11 venv);
2. ``blender`` on ``PATH``;
3. ``bpy`` importable by the running Python (run in a subprocess all the same: bpy keeps global
   state and pins its own numpy).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile

from ..core.errors import ExternalToolError, MissingDependencyError, OptionError
from ..io.atomic import atomic_write
from .gltf import write_glb

__all__ = ["BLENDER_VARIABLE", "Blender", "find_blender", "write_fbx"]

#: The environment variable naming the Blender (or bpy Python) to use.
BLENDER_VARIABLE = "FORCERIG_BLENDER"

#: The script Blender runs: glTF in, FBX out.
SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "blender_fbx.py")

HOW_TO_GET_BLENDER = (
    "writing FBX needs Blender: install it (e.g. `apt install blender`, or `pip install bpy` "
    "in a Python 3.11 venv) and put `blender` on PATH or set FORCERIG_BLENDER to the blender "
    "executable or to that venv's python"
)


@dataclasses.dataclass(frozen=True)
class Blender:
    """A way to run a Python script inside Blender.

    Attributes
    ----------
    executable : str
        A ``blender`` executable or a Python that imports ``bpy``.
    kind : {"blender", "python"}
    origin : str
        Where it was found: ``FORCERIG_BLENDER``, ``PATH`` or ``this Python``.
    """

    executable: str
    kind: str
    origin: str

    def command(self, script: str, *arguments: str) -> list[str]:
        """The command line that runs ``script`` with ``arguments`` in this Blender."""
        if self.kind == "python":
            return [self.executable, script, *arguments]
        return [self.executable, "--background", "--factory-startup", "--python-exit-code", "1",
                "--python", script, "--", *arguments]


def _kind_of(executable: str) -> str:
    return "python" if os.path.basename(executable).lower().startswith("python") else "blender"


def find_blender(environ=None) -> Blender:
    """The Blender to export FBX with (see the module's docstring for the order).

    Parameters
    ----------
    environ : mapping, optional
        The environment to read ``FORCERIG_BLENDER`` and ``PATH`` from (default: ``os.environ``).

    Returns
    -------
    Blender

    Raises
    ------
    MissingDependencyError
        No Blender found, or ``FORCERIG_BLENDER`` names no executable file.
    """
    environ = os.environ if environ is None else environ
    named = environ.get(BLENDER_VARIABLE, "").strip()
    if named:
        found = shutil.which(named, path=environ.get("PATH"))
        if found is None or not os.path.isfile(found):
            raise MissingDependencyError(
                f"{BLENDER_VARIABLE}={named!r} is not an executable file; "
                f"point it at a blender executable or at a python that can import bpy"
            )
        return Blender(found, _kind_of(found), BLENDER_VARIABLE)
    found = shutil.which("blender", path=environ.get("PATH"))
    if found is not None:
        return Blender(found, "blender", "PATH")
    if importlib.util.find_spec("bpy") is not None:
        return Blender(sys.executable, "python", "this Python")
    raise MissingDependencyError(HOW_TO_GET_BLENDER)


def _chunks(path: str, size: int = 1 << 20):
    with open(path, "rb") as handle:
        while block := handle.read(size):
            yield block


def write_fbx(rig, path, *, blender: Blender | None = None, timeout: float = 600.0) -> None:
    """Write ``rig`` as a binary FBX through Blender, atomically.

    Parameters
    ----------
    rig : Rig
    path : str or os.PathLike
        The ``.fbx`` to write; its folder must exist. An existing file is replaced only once
        the new one is complete.
    blender : Blender, optional
        Default: :func:`find_blender`.
    timeout : float
        Seconds Blender may take.

    Raises
    ------
    MissingDependencyError
        No Blender (the message says how to get one).
    ExternalToolError
        Blender failed or timed out (its last error line is quoted); nothing is written.
    OptionError
        The destination folder does not exist, or the destination is a folder.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise OptionError(f"cannot write {path!r}: folder {folder!r} does not exist")
    if os.path.isdir(path):
        raise OptionError(f"cannot write {path!r}: it is a folder")
    blender = blender or find_blender()
    with tempfile.TemporaryDirectory(prefix="forcerig-fbx-") as work:
        source, target = os.path.join(work, "rig.glb"), os.path.join(work, "rig.fbx")
        write_glb(rig, source)
        command = blender.command(SCRIPT, source, target)
        try:
            done = subprocess.run(command, capture_output=True, text=True, timeout=timeout,
                                  stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired:
            raise ExternalToolError(
                f"Blender ({blender.executable}) took over {timeout:g} s to export FBX", path
            ) from None
        except OSError as error:
            raise ExternalToolError(
                f"cannot run Blender ({blender.executable}): {error.strerror or error}", path
            ) from None
        if done.returncode != 0 or not os.path.isfile(target) or os.path.getsize(target) == 0:
            raise ExternalToolError(
                f"Blender ({blender.executable}, from {blender.origin}) could not export FBX: "
                f"{_last_error(done)}", path
            )
        atomic_write(path, _chunks(target))


def _last_error(done: subprocess.CompletedProcess) -> str:
    lines = [line.strip() for line in (done.stderr or "").splitlines() if line.strip()]
    for line in reversed(lines):
        if line.startswith("FORCERIG_FBX_ERROR "):
            return line.split(" ", 1)[1]
    if lines:
        return lines[-1][:300]
    return f"exit status {done.returncode}"
