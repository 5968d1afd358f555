"""What the user gave, checked before any work: the options, the output files and folders,
and whether the rig is usable."""

from __future__ import annotations

import os
import sys
import warnings

from ..core.defaults import DEFAULT_FORMAT, FORMATS
from .terminal import display_name

def pipeline_kwargs(args) -> dict:
    kwargs = {"voxel_size": args.voxel_size, "octree_level": args.octree_level,
              "n_rays": args.n_rays, "directions": args.directions, "backend": args.backend,
              "memory_limit": args.memory_limit}
    if getattr(args, "max_refinement", None) is not None:
        kwargs["max_refinement"] = args.max_refinement
    if hasattr(args, "method"):
        kwargs["method"] = args.method
    if getattr(args, "placement", None) is not None:
        kwargs["placement"] = args.placement
    if getattr(args, "binding", None) is not None:
        kwargs["binding"] = args.binding
    if hasattr(args, "joints_per_vertex"):
        kwargs["joints_per_vertex"] = args.joints_per_vertex
    return kwargs


def options_of(args, kwargs=None):
    """Every option checked at once, before any file is read or any work done."""
    from ..core.options import make_options

    options = make_options(**(pipeline_kwargs(args) if kwargs is None else kwargs))
    if hasattr(args, "backend"):
        from ..field.rays import resolve_backend

        resolve_backend(options.backend)  # a backend that is not installed, before the work
    from ..core.defaults import PLACEMENTS

    if options.skeleton.placement not in PLACEMENTS:
        from ..skeleton.placement import load_placement

        load_placement(options.skeleton.placement)  # a missing or bad file, before the work
    return options


def check_output_file(path, *, inputs=(), suffixes=None, what="output", flag="-o"):
    from ..io.atomic import check_output

    return check_output(path, inputs=[p for p in inputs if p], suffixes=suffixes, what=what,
                        flag=flag)


_FORMAT_NAMES = {"glb": "a glTF binary", "json": "skeleton JSON", "rignet": "RigNet text",
                 "fbx": "binary FBX"}


def output_path(model: str, output: str | None, fmt: str | None, *,
                inputs=()) -> tuple[str, str]:
    """The rig's output file and format, checked before the work.

    With no ``-o`` the output goes to the current folder under MODEL's name; if that is one
    of the inputs (``forcerig rig fox.glb`` beside fox.glb) it becomes ``NAME.rig.glb`` and the
    user is told. An explicit ``-o`` must have the suffix of ``--format`` and may not be an
    input.
    """
    from ..core.errors import OutputError, quote_name

    inputs = [model, *inputs]
    if output is None:
        fmt = fmt or DEFAULT_FORMAT
        stem = os.path.splitext(os.path.basename(model))[0]
        suffix = ".skeleton.json" if fmt == "json" else FORMATS[fmt]
        output = stem + suffix
        from ..io.atomic import same_file

        clash = next((p for p in inputs if p and same_file(output, p)), None)
        if clash is not None:
            chosen = stem + ".rig" + suffix
            print(f"forcerig: writing {quote_name(chosen)}: the default name "
                  f"{quote_name(output)} is the input {quote_name(clash)}, which forcerig "
                  "never overwrites", file=sys.stderr)
            output = chosen
        return check_output_file(output, inputs=inputs, suffixes=(FORMATS[fmt],)), fmt
    check_output_file(output, inputs=inputs)  # where it goes first, then what it is called
    suffix = os.path.splitext(output)[1].lower()
    by_suffix = {v: k for k, v in FORMATS.items()}
    if fmt is None:
        fmt = by_suffix.get(suffix)
        if fmt is None:
            hint = " (forcerig writes glTF as a binary: .glb)" if suffix == ".gltf" else ""
            raise OutputError(f"cannot tell the format of {quote_name(output)} (-o) from its "
                              f"suffix {suffix or '(none)'}{hint}; use .glb, .json, .txt or .fbx, "
                              "or give --format")
    elif by_suffix.get(suffix) != fmt:
        raise OutputError(f"--format {fmt} writes {_FORMAT_NAMES[fmt]}, but -o "
                          f"{quote_name(output)} ends in {suffix or 'no suffix'}; name it "
                          f"{FORMATS[fmt]} or leave out --format")
    return output, fmt


def check_picture(path, inputs, output) -> str:
    from ..core.errors import OutputError, quote_name
    from ..io.atomic import same_file

    picture = check_output_file(path, inputs=inputs, suffixes=(".png",), what="picture",
                                flag="--picture")
    if output is not None and same_file(picture, output):
        raise OutputError(f"cannot write the picture {quote_name(picture)} (--picture): it is "
                          "also the rig's output (-o); give it its own name")
    return picture


def check_folder(folder: str, what: str) -> None:
    """A folder the command creates if missing: it may not be a file, and the nearest folder
    that exists must be writable."""
    from ..core.errors import OutputError, quote_name
    from ..io import atomic

    if os.path.exists(folder) and not os.path.isdir(folder):
        raise OutputError(f"cannot write the {what} {quote_name(folder)} (-o): it is a file, "
                          "not a folder")
    existing = os.path.abspath(folder)
    while not os.path.exists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        raise OutputError(f"cannot write the {what} {quote_name(folder)} (-o): "
                          f"{quote_name(atomic.as_given(existing, folder))} is a file, not a "
                          "folder")
    if not atomic.folder_writable(existing):
        raise OutputError(f"cannot write the {what} {quote_name(folder)} (-o): no permission "
                          f"to create files in folder {quote_name(atomic.as_given(existing, folder))}")


def check_view_options(args, output: str, fmt: str) -> str | None:
    """Refuse --weights/--view misuse before the work; return the viewer page's path, if any."""
    from ..core.errors import OptionError

    if args.weights is not None and not args.picture:
        raise OptionError("--weights colours the picture: give --picture PNG too")
    if not args.view:
        return None
    if fmt != "glb":
        raise OptionError(f"--view shows a .glb rig; the output {display_name(output)} is {fmt}")
    return check_output_file(os.path.splitext(output)[0] + ".html", inputs=[args.model],
                             suffixes=(".html",), what="viewer page", flag="--view")


def unusable_check(args, result, progress) -> None:
    """Refuse a one-joint rig unless --allow-single-joint (then say what it is)."""
    from ..pipeline import check_usable, is_usable

    if getattr(args, "allow_single_joint", False):
        if not is_usable(result.skeleton):
            warnings.warn(f"the skeleton has {result.skeleton.n_joints} joint(s) and no bone; "
                          "written because of --allow-single-joint", stacklevel=2)
        return
    check_usable(result, progress=progress, flag="--allow-single-joint",
                 voxel_flag="--voxel-size")
