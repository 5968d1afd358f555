"""The commands of ``forcerig``: each checks what it writes before the work, calls the
library and prints a summary."""

from __future__ import annotations

import os
import time

from .checks import (check_folder, check_output_file, check_picture, check_view_options,
                     options_of, output_path, pipeline_kwargs, unusable_check)
from .terminal import TerminalProgress, display_name, first_run_notice, say, timing_line

def cmd_field(args) -> int:
    import numpy as np

    from ..pipeline import field_with

    options = options_of(args)
    if args.output:
        check_output_file(args.output, inputs=[args.model], suffixes=(".npz",))
    progress = TerminalProgress(not args.quiet)
    first_run_notice(args, progress, options, until="field")
    field = field_with(args.model, options, progress)
    grid, model = field.grid, field.model
    if args.output:
        import io

        from ..io.atomic import atomic_write

        with progress.stage("write"):
            buffer = io.BytesIO()
            np.savez_compressed(
                buffer, shape=np.array(grid.shape), origin=grid.origin,
                voxel_size=grid.voxel_size, voxels=grid.voxels,
                points=model.to_input(grid.centers), vectors=field.vectors,
                magnitude=field.magnitude, shortest=model.length_to_input(field.shortest),
                escaped=field.escaped, scale=model.scale, offset=model.offset)
            atomic_write(args.output, [buffer.getvalue()])
    shown = field.magnitude
    say(args,
        f"model:     {display_name(model.source)}",
        f"triangles: {len(model.faces)} in {model.n_parts} part(s)"
        f" ({int((~grid.skin_faces).sum())} buried inside other parts)",
        f"grid:      {grid.shape[0]} x {grid.shape[1]} x {grid.shape[2]} at voxel size "
        f"{grid.voxel_size:.5g}",
        f"interior:  {grid.n_interior} voxels",
        f"rays:      {field.n_rays_cast} cast for {field.n_pairs} point-direction pairs "
        f"({len(field.directions)} {args.directions} directions, {field.backend}), "
        f"{field.n_escaped} escaped through holes",
        f"force:     |F| min {shown.min():.4g}, median {np.median(shown):.4g}, max {shown.max():.4g}",
        timing_line(field.timings))
    if args.output:
        say(args, f"wrote:     {display_name(args.output)}")
    return 0


def cmd_skeleton(args) -> int:
    from ..export.skeleton_json import write_skeleton_json
    from ..pipeline import skeleton_with

    options = options_of(args)
    if args.output:
        output = check_output_file(args.output, inputs=[args.model], suffixes=(".json",))
    else:
        output, _ = output_path(args.model, None, "json")
    progress = TerminalProgress(not args.quiet)
    first_run_notice(args, progress, options, until="skeleton")
    result = skeleton_with(args.model, options, progress)
    unusable_check(args, result, progress)
    skeleton = result.skeleton
    with progress.stage("write"):
        write_skeleton_json(skeleton, output, options=options)
    say(args, f"model:     {display_name(result.model.source)}",
        f"skeleton:  {skeleton.n_joints} joints, {len(skeleton.bones)} bones, "
        f"{_count_leaves(skeleton)} limb ends",
        timing_line(result.timings), f"wrote:     {display_name(output)}")
    return 0


def _count_leaves(skeleton) -> int:
    return sum(1 for kids in skeleton.children if not kids)


def cmd_rig(args) -> int:
    from ..export import write
    from ..pipeline import rig

    options = options_of(args)
    output, fmt = output_path(args.model, args.output, args.format)
    picture = check_picture(args.picture, [args.model], output) if args.picture else None
    page = check_view_options(args, output, fmt)
    if fmt == "fbx":  # find Blender before the work, not after it
        from ..export.fbx import find_blender

        find_blender()
    progress = TerminalProgress(not args.quiet)
    first_run_notice(args, progress, options)
    result = rig(args.model, options=options, progress=progress, allow_single_joint=True)
    unusable_check(args, result, progress)
    weights = _weights_of(result, args.weights)
    drawn = None
    if picture:
        # Drawn before the rig is written: a picture that fails leaves no rig behind either.
        with progress.stage("picture"):
            drawn = _draw(result, weights=weights)
    with progress.stage("write"):
        write(result, output, format=fmt)
        if drawn is not None:
            from ..io.atomic import atomic_write

            atomic_write(picture, [drawn])
    _summarise_rig(args, result, output)
    if picture:
        say(args, f"picture:   {display_name(picture)}")
    if page:
        _write_view(args, output, page)
    return 0


def _summarise_rig(args, result, output):
    skeleton = result.skeleton
    model = result.model
    say(args, f"model:     {display_name(model.source)} ({len(model.input_faces)} triangles, "
              f"{model.n_parts} part(s))",
        f"skeleton:  {skeleton.n_joints} joints, {len(skeleton.bones)} bones, "
        f"{_count_leaves(skeleton)} limb ends",
        f"binding:   {result.binding.method}, {result.binding.joints.shape[1]} joints per vertex",
        timing_line(result.timings), f"wrote:     {display_name(output)}")


def _draw(result, *, weights=None, vertices=None, skeleton=None, title=None) -> bytes:
    """The PNG of the mesh and its skeleton from three sides, following the model's facing."""
    import io

    from ..render import facing, render_rig

    model = result.model
    title = title or os.path.basename(model.source)
    values = None
    if weights is not None:
        joint, values = weights
        title += f" - skin weights of {result.skeleton.names[joint]}"
    buffer = io.BytesIO()
    render_rig(buffer, model.input_vertices if vertices is None else vertices, model.input_faces,
               skeletons=[(skeleton or result.skeleton, "tab:red", "forcerig")],
               views=("front", "side", "top"), title=title, joint_labels=True,
               vertex_weights=values,
               front=facing(model.input_vertices, model.input_faces))
    return buffer.getvalue()


def cmd_bind(args) -> int:
    from ..export import read_skeleton, write
    from ..io.model import load
    from ..core.results import Rig
    from ..binding.skinning import bind

    kwargs = {"joints_per_vertex": args.joints_per_vertex}
    if args.binding is not None:
        kwargs["binding"] = args.binding
    if args.voxel_size is not None:
        kwargs["voxel_size"] = args.voxel_size
    options = options_of(args, kwargs)
    output, fmt = output_path(args.model, args.output, args.format, inputs=[args.skeleton])
    progress = TerminalProgress(not args.quiet)
    progress("load", 0, 1)
    model = load(args.model)
    skeleton = read_skeleton(args.skeleton, model=model)
    progress("load", 1, 1)
    progress("bind", 0, 1)
    clock = time.perf_counter()
    binding = bind(model, skeleton, method=options.binding,
                   joints_per_vertex=options.joints_per_vertex, voxel_size=options.voxel_size)
    result = Rig(model=model, skeleton=skeleton, binding=binding, options=options,
                 timings={"bind": time.perf_counter() - clock})
    progress("bind", 1, 1)
    with progress.stage("write"):
        write(result, output, format=fmt)
    _summarise_rig(args, result, output)
    return 0


def cmd_pose(args) -> int:
    from ..export import write_posed
    from ..export.gltf import read_glb
    from ..motion.posing import parse_rotation, pose

    check_output_file(args.output, inputs=[args.rig], suffixes=(".obj", ".glb"))
    picture = check_picture(args.picture, [args.rig], args.output) if args.picture else None
    rotations = {}
    for text in args.rotate:
        joint, matrix = parse_rotation(text)
        # A joint rotated twice turns by the first rotation, then the second.
        rotations[joint] = matrix @ rotations[joint] if joint in rotations else matrix
    rig = read_glb(args.rig)
    vertices = pose(rig, rotations)
    write_posed(args.output, vertices, rig.model.input_faces, model=rig.model)
    say(args, f"posed:     {len(rotations)} joint(s) of {rig.skeleton.n_joints}",
        f"wrote:     {display_name(args.output)}")
    if picture:
        from ..io.atomic import atomic_write

        atomic_write(picture, [_draw_posed(rig, rotations, vertices)])
        say(args, f"picture:   {display_name(picture)}")
    return 0


def cmd_eval(args) -> int:
    from .. import evaluate
    from ..core.errors import OptionError

    if args.dataset:
        options_of(args)
        if not os.path.isdir(args.dataset):
            from ..core.errors import InputError

            raise InputError("no such folder (--dataset)", args.dataset)
        check_folder(args.output, "report folder")
        from ..io.atomic import same_file

        if same_file(args.output, args.dataset):
            from ..core.errors import OutputError, quote_name

            raise OutputError(f"cannot write the report folder {quote_name(args.output)} (-o): "
                              f"it is the --dataset folder {quote_name(args.dataset)}; give "
                              "the report a folder of its own")
        first_run_notice(args)
        report = evaluate.evaluate_dataset(args.dataset, args.output,
                                           progress=TerminalProgress(not args.quiet),
                                           **pipeline_kwargs(args))
        say(args, evaluate.summary_text(report),
            f"wrote:     {display_name(os.path.join(args.output, 'report.md'))} "
            "(+ report.json, pictures)")
        return 0
    if not (args.predicted and args.reference):
        raise OptionError("give PREDICTED and REFERENCE rigs, or --dataset DIR")
    metrics = evaluate.evaluate_files(args.predicted, args.reference, mesh=args.mesh)
    say(args, *evaluate.metric_lines(metrics))
    return 0


def cmd_demo(args) -> int:
    from ..data import DEMO_MODEL
    from ..export import write
    from ..io.atomic import atomic_write
    from ..core.options import RigOptions
    from ..pipeline import rig
    from ..viewer import write_viewer

    check_folder(args.output, "output folder")
    stem = os.path.join(args.output, os.path.splitext(os.path.basename(DEMO_MODEL))[0])
    if os.path.isdir(args.output):
        check_output_file(stem + ".glb")
        check_output_file(stem + ".png", what="picture")
        check_output_file(stem + ".html", what="viewer page")
    progress = TerminalProgress(not args.quiet)
    first_run_notice(args, progress, RigOptions())
    result = rig(DEMO_MODEL, progress=progress)
    with progress.stage("picture"):
        drawn = _draw(result)
    with progress.stage("write"):
        os.makedirs(args.output, exist_ok=True)
        write(result, stem + ".glb")
        atomic_write(stem + ".png", [drawn])
        write_viewer(stem + ".glb", stem + ".html")
    _summarise_rig(args, result, stem + ".glb")
    say(args, f"picture:   {display_name(stem + '.png')}",
        f"viewer:    {display_name(stem + '.html')} "
        "(open it in a browser: bend joints, see the weights)",
        "or open the .glb in any glTF viewer (or Blender: File > Import > glTF) to see it move")
    return 0


def _weights_of(result, joint):
    """``(joint index, (n,) weights)`` of the joint named by --weights, or None."""
    if joint is None:
        return None
    from ..motion.posing import find_joint

    index = find_joint(result.skeleton, joint)
    return index, result.binding.dense(result.skeleton.n_joints)[:, index]


def _draw_posed(rig, rotations, vertices) -> bytes:
    import types

    from ..motion.posing import posed_joints

    skeleton = rig.skeleton
    posed = types.SimpleNamespace(positions=posed_joints(skeleton, rotations),
                                  bones=skeleton.bones, names=skeleton.names)
    from ..motion.posing import find_joint

    turned = ", ".join(skeleton.names[find_joint(skeleton, j)] for j in rotations)
    return _draw(rig, vertices=vertices, skeleton=posed,
          title=f"{os.path.basename(rig.model.source)} posed" + (f" ({turned})" if turned else ""))


def _write_view(args, rig_path: str, page: str | None) -> None:
    from ..viewer import open_in_browser, write_viewer

    page = write_viewer(rig_path, page)
    say(args, f"viewer:    {display_name(page)}")
    if not args.no_open and not open_in_browser(page):
        say(args, f"           (no browser to open it from here: open {display_name(page)} in one)")


def cmd_view(args) -> int:
    _write_view(args, args.rig, args.output)
    return 0


def cmd_batch(args) -> int:
    from .. import batch

    paths = batch.find_meshes(args.folder, exclude=args.output)
    if not paths:
        from ..core.errors import InputError

        raise InputError("holds no mesh file (OBJ, PLY, STL, OFF, GLB or glTF)", args.folder)
    run = batch.rig_many(paths, args.output, root=args.folder, format=args.format,
                         jobs=args.jobs, timeout=args.timeout, dask=args.dask,
                         resume=not args.redo, allow_single_joint=args.allow_single_joint,
                         **pipeline_kwargs(args))
    first_run_notice(args)
    counts = batch.report(run, quiet=args.quiet)
    return 1 if counts["failed"] or counts["timeout"] else 0


def cmd_train(args) -> int:
    from ..core.errors import InputError, OutputError, quote_name
    from ..skeleton.placement import train_placement

    out = args.output
    if not out.lower().endswith(".json"):
        raise OutputError(f"a placement file ends in .json, got -o {quote_name(out)}")
    if os.path.isdir(out):
        raise OutputError(f"cannot write {quote_name(out)} (-o): it is a folder")
    parent = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(parent):
        raise OutputError(f"cannot write {quote_name(out)} (-o): no folder {quote_name(parent)}")
    for folder in args.dataset:
        if not os.path.isdir(folder):
            raise InputError("no such folder", folder)
    options = options_of(args)
    progress = TerminalProgress(not args.quiet)
    placement = train_placement(args.dataset, seed=args.seed, options=options,
                                progress=lambda name, done, total: progress("train", done,
                                                                             total))
    placement.save(out)
    say(args, f"wrote {out} ({placement.meta['n_chains']} chains of "
              f"{len(placement.meta['models'])} models)")
    return 0


COMMANDS = {
    "train": cmd_train,
    "view": cmd_view,
    "rig": cmd_rig,
    "batch": cmd_batch,
    "field": cmd_field,
    "skeleton": cmd_skeleton,
    "bind": cmd_bind,
    "pose": cmd_pose,
    "eval": cmd_eval,
    "demo": cmd_demo,
}
