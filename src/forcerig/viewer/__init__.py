"""A rig in the browser: one self-contained HTML page that shows a skinned ``.glb``.

The page holds everything it needs, so it opens from ``file://`` with no network: the rig (the
``.glb`` as base64), three.js (:data:`THREE_VERSION`, MIT licence; its renderer, glTF loader and
orbit controls bundled into ``three.bundle.min.js`` from the npm package by ``make
viewer-assets``), the viewer's own script (``viewer.js``) and a summary of the rig. It shows the
mesh with the skeleton drawn over it (joint names on hover), the skin weights of the clicked
joint as a heat map (the colours of :data:`forcerig.render.WEIGHT_COLOURS`), the demo animation
with play/pause, a slider per selected joint that bends it (three.js skins the mesh by linear
blend skinning from the file's joints, weights and inverse bind matrices, as glTF defines it;
paper §3.4), and the rig's joints, bones, vertices and the options that made it.

The page exposes ``window.forcerigViewer`` (``ready``, ``selectJoint(j)``, ``setBend(j,
degrees)``, ``jointScreenPosition(j)``, ``meshColours()``, ``skinnedPositions()``, ...) for
scripts and tests.
"""

from __future__ import annotations

import base64
import json
import os
import sys

from ..core.errors import InputError

__all__ = ["THREE_VERSION", "open_in_browser", "summary", "viewer_html", "write_viewer"]

#: The three.js release bundled (npm package ``three``; pinned in tools/viewer/package.json).
THREE_VERSION = "0.187.0"

_HERE = os.path.dirname(os.path.abspath(__file__))
_PAGE_SUFFIXES = (".html", ".htm")


def _read_asset(name: str) -> str:
    with open(os.path.join(_HERE, name), encoding="utf-8") as handle:
        return handle.read()


def summary(rig, gltf: dict | None = None, *, source: str = "") -> dict:
    """What the page's summary panel shows, and what the page needs to place its camera.

    Parameters
    ----------
    rig : Rig
        As read by :func:`forcerig.export.read_glb`.
    gltf : dict, optional
        The file's glTF JSON: its generator and forcerig's ``extras`` (the options as written).
    source : str
        The rig file's name, the title when the file does not name its model.

    Returns
    -------
    dict
        JSON-ready: ``title``, ``joints``, ``bones``, ``limb_ends``, ``vertices``,
        ``triangles``, ``binding``, ``joints_per_vertex``, ``generator``, ``options``,
        ``joint_names``, ``front`` (the model's facing, :func:`forcerig.render.facing`),
        ``up_vector``, ``ramp`` (weight colours), ``note``.
    """
    import numpy as np

    from ..render import WEIGHT_COLOURS, facing

    gltf = gltf or {}
    skins = gltf.get("skins") or [{}]
    extras = ((skins[0].get("extras") or {}).get("forcerig") or {}) if skins else {}
    skeleton, model, binding = rig.skeleton, rig.model, rig.binding
    vertices = np.asarray(model.input_vertices, dtype=np.float64)
    faces = np.asarray(model.input_faces, dtype=np.int64)
    per_vertex = int(np.asarray(binding.joints).shape[1]) if np.asarray(binding.joints).ndim == 2 else 0
    note = None
    if per_vertex > 4:
        note = (f"This rig binds each vertex to {per_vertex} joints; three.js skins with the "
                "first four (JOINTS_0), which hold the largest weights.")
    front = facing(vertices, faces, "y") if len(faces) else np.array([0.0, 0.0, 1.0])
    return {
        "title": extras.get("source") or source or "rig",
        "joints": int(skeleton.n_joints),
        "bones": int(len(skeleton.bones)),
        "limb_ends": int(sum(1 for kids in skeleton.children if not kids)),
        "vertices": int(len(vertices)),
        "triangles": int(len(faces)),
        "binding": extras.get("binding") or getattr(binding, "method", None),
        "joints_per_vertex": per_vertex,
        "generator": (gltf.get("asset") or {}).get("generator"),
        "options": extras.get("options"),
        "joint_names": [str(n) for n in skeleton.names],
        "front": [float(v) for v in front],
        "up_vector": [0.0, 1.0, 0.0],
        "ramp": [list(c) for c in WEIGHT_COLOURS],
        "note": note,
    }


#: A 1 x 1 grey PNG, in place of a texture the rig names but that is not there.
_GREY_PNG = "iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAIAAACQd1PeAAAADElEQVR42mM4c+YMAATMAmUHZ7aAAAAAAElFTkSuQmCC"
_MIME = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".webp": "image/webp",
         ".ktx2": "image/ktx2"}


def _self_contained(data: bytes, source: str) -> tuple[bytes, list[str]]:
    """The glTF binary with every file it refers to (textures, buffers) inside it as data URIs.

    A ``.glb`` may name images or buffers by a path beside it; the page must not fetch them
    (nor can it, from ``file://``). Those present are read in; a missing image becomes a grey
    pixel (its name returned), a missing buffer is an error. A file that names none comes back
    unchanged.

    Raises
    ------
    InputError
        A buffer the file needs is not there.
    """
    from urllib.parse import unquote

    from ..export.gltf import pack_glb, parse_glb

    gltf, blob = parse_glb(data, source)
    folder = os.path.dirname(os.path.abspath(source))
    changed, missing = False, []
    for key in ("images", "buffers"):
        for item in gltf.get(key) or []:
            uri = item.get("uri") if isinstance(item, dict) else None
            if not isinstance(uri, str) or uri.startswith("data:"):
                continue
            path = os.path.join(folder, unquote(uri))
            if os.path.isfile(path):
                with open(path, "rb") as handle:
                    payload = base64.b64encode(handle.read()).decode("ascii")
                mime = (_MIME.get(os.path.splitext(path)[1].lower(), "application/octet-stream")
                        if key == "images" else "application/octet-stream")
                item["uri"] = f"data:{mime};base64,{payload}"
            elif key == "images":
                item["uri"] = f"data:image/png;base64,{_GREY_PNG}"
                missing.append(uri)
            else:
                raise InputError(f"its buffer {uri!r} is not in {folder!r}", source)
            changed = True
    if not changed:
        return data, missing
    return pack_glb(gltf, blob), missing


def _plain_summary(source: str, error: InputError) -> dict:
    """The summary of a skinned ``.glb`` that :func:`read_glb` refused, from its JSON alone.

    Re-raises ``error`` unless the file is a glTF binary with a node that has a mesh and a skin.
    """
    from ..export.gltf import parse_glb
    from ..render import WEIGHT_COLOURS

    try:
        with open(source, "rb") as handle:
            gltf, _ = parse_glb(handle.read(), source)
    except (OSError, InputError):
        raise error from None
    nodes = gltf.get("nodes") or []
    skinned = [n for n in nodes if isinstance(n, dict) and "mesh" in n and "skin" in n]
    if not skinned:
        raise error
    try:
        skin = gltf["skins"][skinned[0]["skin"]]
        joints = list(skin.get("joints") or [])
        joint_set = set(joints)
        bones = sum(1 for j in joints for c in (nodes[j].get("children") or []) if c in joint_set)
        primitives = gltf["meshes"][skinned[0]["mesh"]].get("primitives") or []
        accessors = gltf.get("accessors") or []
        vertices = sum(accessors[p["attributes"]["POSITION"]]["count"] for p in primitives)
        triangles = sum(accessors[p["indices"]]["count"] // 3 if "indices" in p
                        else accessors[p["attributes"]["POSITION"]]["count"] // 3
                        for p in primitives)
        names = [str(nodes[j].get("name") or f"joint {k}") for k, j in enumerate(joints)]
        per_vertex = 4 * sum(1 for key in (primitives[0].get("attributes") or {})
                             if key.startswith("JOINTS_")) if primitives else 0
    except (KeyError, IndexError, TypeError, AttributeError):
        raise error from None
    return {
        "title": os.path.basename(source), "joints": len(joints), "bones": bones,
        "limb_ends": None, "vertices": int(vertices), "triangles": int(triangles),
        "binding": None, "joints_per_vertex": per_vertex or None,
        "generator": (gltf.get("asset") or {}).get("generator"), "options": None,
        "joint_names": names, "front": [0.0, 0.0, 1.0], "up_vector": [0.0, 1.0, 0.0],
        "ramp": [list(c) for c in WEIGHT_COLOURS],
        "note": f"forcerig cannot read this file as one rig ({error.message}); it is shown as "
                "three.js reads it.",
    }


def _script_safe(text: str) -> str:
    """Script text that cannot end its ``<script>`` element early.

    Only ``</script`` (any case) and ``<!--`` do; in JavaScript source they can stand only in
    strings, regular expressions and comments, where ``<\\/`` and ``<\\!--`` mean the same.
    """
    import re

    text = re.sub(r"</(script)", r"<\\/\1", text, flags=re.IGNORECASE)
    return text.replace("<!--", "<\\!--")


def viewer_html(rig_path) -> str:
    """The viewer page of a skinned ``.glb``, as text.

    Parameters
    ----------
    rig_path : str or os.PathLike
        A skinned glTF binary, such as ``forcerig rig`` writes.

    Returns
    -------
    str
        A complete HTML document that needs no other file and no network.

    Raises
    ------
    InputError
        The file is missing, not a glTF binary, or has no skinned mesh.
    """
    from .. import __version__
    from ..export.gltf import parse_glb, read_glb

    source = os.fspath(rig_path)
    try:
        rig = read_glb(source)
    except InputError as error:
        # A skinned glTF that forcerig cannot take as one rig (a skin of several joint trees,
        # say) still shows as three.js reads it, with what its JSON says.
        info = _plain_summary(source, error)
        with open(source, "rb") as handle:
            data = handle.read()
    else:
        with open(source, "rb") as handle:
            data = handle.read()
        gltf, _ = parse_glb(data, source)
        info = summary(rig, gltf, source=os.path.basename(source))
    data, missing = _self_contained(data, source)
    if missing:
        info["note"] = " ".join(filter(None, [
            info.get("note"), f"Not found beside the rig, so drawn plain grey: {', '.join(missing)}."]))
    fields = {
        "title": _html_text(info["title"]),
        "generator": _html_text(f"forcerig {__version__}"),
        "summary": json.dumps(info, ensure_ascii=True, allow_nan=False).replace("<", "\\u003c"),
        "glb": base64.b64encode(data).decode("ascii"),
        "three_version": THREE_VERSION,
        "three": _script_safe(_read_asset("three.bundle.min.js")),
        "viewer": _script_safe(_read_asset("viewer.js")),
    }
    page = _read_asset("page.html")
    # One pass over the template, so that no field's text is read as another placeholder.
    import re

    return re.sub(r"\{\{(\w+)\}\}", lambda m: fields[m.group(1)], page)


def _html_text(text: str) -> str:
    import html

    return html.escape(str(text), quote=True)


def write_viewer(rig_path, output=None) -> str:
    """Write the viewer page of a rig, atomically.

    Parameters
    ----------
    rig_path : str or os.PathLike
        A skinned ``.glb``.
    output : str or os.PathLike, optional
        The page, ``.html`` or ``.htm``; by default ``rig_path`` with ``.html``.

    Returns
    -------
    str
        The page's path.

    Raises
    ------
    InputError
        The rig cannot be read.
    OptionError
        The output is not an ``.html`` file, is the rig itself, or its folder does not exist.
    """
    from ..io.atomic import atomic_write, check_output

    source = os.fspath(rig_path)
    if output is None:
        output = os.path.splitext(source)[0] + ".html"
    output = check_output(output, inputs=[source], suffixes=_PAGE_SUFFIXES, what="viewer page")
    page = viewer_html(source)
    atomic_write(output, [page.encode("utf-8")])
    return output


def open_in_browser(path) -> bool:
    """Open a page in the default browser; False where there is none to open it in.

    On Linux without a display (``DISPLAY`` / ``WAYLAND_DISPLAY``) nothing is tried: Python's
    :mod:`webbrowser` would fall back to a text browser in the terminal.
    """
    import pathlib
    import webbrowser

    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        return False
    try:
        return bool(webbrowser.open(pathlib.Path(path).resolve().as_uri()))
    except webbrowser.Error:
        return False
