"""The clips shipped with forcerig (``forcerig/data/clips``): walk, run, idle, jump, wave and
cheer for humanoids, walk and gallop for quadrupeds.

``index.json`` lists each clip's name, body plan, file, animation, licence and source; the
bones' roles are read from their names (:func:`forcerig.body.names.roles_of`) as for any clip.
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass

from ..core.errors import InputError

__all__ = ["LibraryEntry", "library_entries", "library_clip", "LIBRARY"]

#: The shipped clips' folder.
LIBRARY = os.path.join(os.path.dirname(os.path.dirname(__file__)), "data", "clips")


@dataclass(frozen=True)
class LibraryEntry:
    """One shipped clip, as ``index.json`` lists it.

    Attributes
    ----------
    name : str
        The name a user asks for (``walk``); names repeat across plans.
    plan : str
        The body plan it is for.
    file : str
        Its ``.glb``, an absolute path.
    animation : str
        The animation's name inside the file.
    naming : str
        The bone naming convention of its skeleton.
    source, licence : str
        Where it comes from (repository @ commit, path) and its licence, as stated there.
    loop : bool
        Whether it is made to loop.
    """

    name: str
    plan: str
    file: str
    animation: str
    naming: str
    source: str
    licence: str
    loop: bool


def _index(folder):
    path = os.path.join(folder, "index.json")
    try:
        with open(path, encoding="utf-8") as handle:
            return json.load(handle)
    except (OSError, ValueError) as exc:
        raise InputError(f"the clip library's index cannot be read ({exc})", path) from None


def library_entries(folder=None) -> list[LibraryEntry]:
    """Every clip of the library, in the index's order."""
    folder = folder or LIBRARY
    return [LibraryEntry(name=c["name"], plan=c["plan"], file=os.path.join(folder, c["file"]),
                         animation=c["animation"], naming=c["naming"], source=c["source"],
                         licence=c["licence"], loop=bool(c.get("loop")))
            for c in _index(folder)["clips"]]


def library_clip(name: str, *, plan: str | None = None, folder=None):
    """The shipped clip called ``name``, for ``plan`` where clips of several plans share the
    name (default: the first listed, the humanoid's), with roles and plan set.

    Raises
    ------
    InputError
        No clip of that name (the message lists the names there are).
    """
    entries = library_entries(folder)
    found = [e for e in entries if e.name == name]
    if not found:
        names = sorted({e.name for e in entries})
        raise InputError(f"is neither a clip file nor a shipped clip (shipped: {', '.join(names)})",
                         name)
    entry = next((e for e in found if e.plan == plan), found[0])
    # start-up time: listing the clips (the Blender add-on's menu) loads no scipy
    from .gltf_clip import read_gltf_clip

    clip = read_gltf_clip(entry.file, entry.animation)
    return dataclasses.replace(clip.read_roles(plan=entry.plan), name=entry.name,
                               source=f"{entry.name} (shipped clip)")
