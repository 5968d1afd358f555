"""The commands of ``forcerig``: each checks what it writes before the work, calls the
library and prints a summary."""

from __future__ import annotations

import dataclasses
import io
import json
import os
import sys
import time
import types

import numpy as np

from .checks import (check_folder, check_output_file, check_picture, check_view_options,
                     options_of, output_path, pipeline_kwargs, unusable_check)
from .terminal import TerminalProgress, display_name, say, timing_line
from ..binding.skinning import bind
from ..body.names import naming_for
from ..body.tables import save_tables
from ..core import compiled
from ..core.defaults import DEFAULT_BACKEND
from ..core.errors import ForcerigError, InputError, OptionError, OutputError, quote_name
from ..core.options import RigOptions
from ..core.results import Rig
from ..data import DEMO_MODEL
from ..export import read_skeleton, write, write_posed
from ..export.animate import OUTPUT_SUFFIXES, animate
from ..export.fbx import find_blender
from ..export.gltf import read_glb
from ..export.skeleton_json import write_skeleton_json
from ..field.rays import resolve_backend
from ..io.atomic import atomic_write, same_file
from ..io.model import load
from ..motion.read import check_clips, list_library, read_bone_map
from ..motion.posing import find_joint, parse_rotation, pose, posed_joints
from ..pipeline import field_with, rig, skeleton_with
from ..render import facing, render_rig
from ..viewer import open_in_browser, write_viewer


def cmd_field(args) -> int:
    options = options_of(args)
    if args.output:
        check_output_file(args.output, inputs=[args.model], suffixes=(".npz",))
    progress = TerminalProgress(not args.quiet)
    first_run_notice(args, progress, options, until="field")
    field = field_with(args.model, options, progress)
    grid, model = field.grid, field.model
    if args.output:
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


def cmd_animate(args) -> int:
    output = args.output
    if output is None:
        output = os.path.splitext(os.path.basename(args.rig))[0] + ".animated.glb"
    output = check_output_file(output, inputs=[args.rig, *args.clips, args.bone_map],
                               suffixes=OUTPUT_SUFFIXES)
    started = time.perf_counter()
    motions = animate(args.rig, args.clips, output, bone_map=args.bone_map,
                      feet=not args.no_feet, keep_animations=not args.replace)
    say(args, f"rig:       {display_name(args.rig)}",
        *(f"animation: {quote_name(m.name)}, {m.n_frames} frames at {m.fps:g} fps "
          f"({(m.n_frames - 1) / m.fps:.2f} s{', loops' if m.loop else ''}), "
          f"{len(m.mapped)} bones matched, root travel x{m.scale:.4g}" for m in motions),
        f"time:      {time.perf_counter() - started:.2f} s",
        f"wrote:     {display_name(output)}")
    return 0


def cmd_clips(args) -> int:
    clips = list_library()
    if args.json:
        print(json.dumps(clips, indent=1))
        return 0
    width = max(len(c["name"]) for c in clips)
    print(f"{'name':<{width}}  {'plan':<9}  {'length':>7}  {'frames':>6}  loop  licence")
    for c in clips:
        print(f"{c['name']:<{width}}  {c['plan']:<9}  {c['seconds']:>6.2f}s  {c['frames']:>6}  "
              f"{'yes ' if c['loop'] else 'no  '}  {c['licence']}")
    return 0


def cmd_rig(args) -> int:
    options = options_of(args)
    output, fmt = output_path(args.model, args.output, args.format,
                              inputs=[*args.animate, args.bone_map])
    if args.animate:  # the clips are read before the rigging, and refused then
        if fmt not in ("glb", "fbx"):
            raise OptionError(f"--animate writes animations into a .glb or .fbx, not {fmt}")
        check_clips(args.animate)
        if args.bone_map:
            read_bone_map(args.bone_map, values=False)
    elif args.bone_map:
        raise OptionError("--map goes with --animate")
    picture = check_picture(args.picture, [args.model], output) if args.picture else None
    page = check_view_options(args, output, fmt)
    if fmt == "fbx":  # find Blender before the work, not after it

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
        if args.animate:
            animate(result, args.animate, output, bone_map=args.bone_map)
        else:
            write(result, output, format=fmt)
        if drawn is not None:
            atomic_write(picture, [drawn])
    _summarise_rig(args, result, output)
    if picture:
        say(args, f"picture:   {display_name(picture)}")
    if page:
        _write_view(args, output, page)
    return 0


def axis_label(vector) -> str:
    """``+Y``, ``-Z`` ... for a unit vector along an axis, else its rounded components."""
    vector = np.asarray(vector, dtype=float).reshape(3)
    k = int(np.argmax(np.abs(vector)))
    if abs(vector[k]) >= 0.999:
        return ("+" if vector[k] > 0 else "-") + "XYZ"[k]
    return "(" + ", ".join(f"{v:.2f}" for v in vector) + ")"


def body_line(body, skeleton) -> str:
    """``body: humanoid (0.96), up +Y, facing +Z, 22 bones (mixamo), T-pose``: what the rig
    is, in one line (the bones are the joints: each is a bone of the exported armature)."""
    bones = f"{skeleton.n_joints} bones"
    if body is None:
        return f"body:      generic, {bones} ({naming_for(None)})"
    text = (f"body:      {body.plan} ({body.confidence:.2f}), up {axis_label(body.up)}, "
            f"facing {axis_label(body.front)}, {bones} ({body.naming or naming_for(body.plan)})")
    if body.plan == "humanoid":
        text += f", {body.rest_pose}-pose" if body.rest_pose in ("T", "A") else ", other pose"
    return text


def _summarise_rig(args, result, output):
    skeleton = result.skeleton
    model = result.model
    say(args, f"model:     {display_name(model.source)} ({len(model.input_faces)} triangles, "
              f"{model.n_parts} part(s))",
        body_line(getattr(result, "body", None), skeleton),
        f"skeleton:  {skeleton.n_joints} joints, {len(skeleton.bones)} bones, "
        f"{_count_leaves(skeleton)} limb ends",
        f"binding:   {result.binding.method}, {result.binding.joints.shape[1]} joints per vertex",
        timing_line(result.timings), f"wrote:     {display_name(output)}")


def _draw(result, *, weights=None, vertices=None, skeleton=None, title=None) -> bytes:
    """The PNG of the mesh and its skeleton from three sides, following the model's facing."""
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
        atomic_write(picture, [_draw_posed(rig, rotations, vertices)])
        say(args, f"picture:   {display_name(picture)}")
    return 0


def cmd_eval(args) -> int:
    # start-up time: the evaluation (scipy.optimize) loads only for this command
    from .. import evaluate

    if args.dataset:
        options_of(args)
        if not os.path.isdir(args.dataset):
            raise InputError("no such folder (--dataset)", args.dataset)
        check_folder(args.output, "report folder")

        if same_file(args.output, args.dataset):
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

    index = find_joint(result.skeleton, joint)
    return index, result.binding.dense(result.skeleton.n_joints)[:, index]


def _draw_posed(rig, rotations, vertices) -> bytes:
    skeleton = rig.skeleton
    posed = types.SimpleNamespace(positions=posed_joints(skeleton, rotations),
                                  bones=skeleton.bones, names=skeleton.names)

    turned = ", ".join(skeleton.names[find_joint(skeleton, j)] for j in rotations)
    return _draw(rig, vertices=vertices, skeleton=posed,
          title=f"{os.path.basename(rig.model.source)} posed" + (f" ({turned})" if turned else ""))


def _write_view(args, rig_path: str, page: str | None) -> None:
    page = write_viewer(rig_path, page)
    say(args, f"viewer:    {display_name(page)}")
    if not args.no_open and not open_in_browser(page):
        say(args, f"           (no browser to open it from here: open {display_name(page)} in one)")


def cmd_view(args) -> int:
    _write_view(args, args.rig, args.output)
    return 0


def cmd_batch(args) -> int:
    from .. import batch  # start-up time: the process pool loads only for this command

    paths = batch.find_meshes(args.folder, exclude=args.output)
    if not paths:
        raise InputError("holds no mesh file (OBJ, PLY, STL, OFF, GLB or glTF)", args.folder)
    run = batch.rig_many(paths, args.output, root=args.folder, format=args.format,
                         jobs=args.jobs, timeout=args.timeout, dask=args.dask,
                         resume=not args.redo, allow_single_joint=args.allow_single_joint,
                         **pipeline_kwargs(args))
    first_run_notice(args)
    counts = batch.report(run, quiet=args.quiet)
    return 1 if counts["failed"] or counts["timeout"] else 0


def cmd_train(args) -> int:
    # start-up time: training loads the evaluation only for this command
    from ..evaluate.training import train_placement, train_tables

    out = args.output
    if not out.lower().endswith(".json"):
        raise OutputError(f"a {'body table' if args.learn_body else 'placement'} file ends in .json, "
                          f"got -o {quote_name(out)}")
    if os.path.isdir(out):
        raise OutputError(f"cannot write {quote_name(out)} (-o): it is a folder")
    parent = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(parent):
        raise OutputError(f"cannot write {quote_name(out)} (-o): no folder {quote_name(parent)}")
    for folder in args.dataset:
        if not os.path.isdir(folder):
            raise InputError("no such folder", folder)
    if args.plan is not None and not args.learn_body:
        raise OptionError("--plan goes with --body-tables (the body stage's tables)")
    options = options_of(args)
    progress = TerminalProgress(not args.quiet)
    if args.learn_body:
        tables = train_tables(args.dataset, options=options, plan=args.plan,
                              progress=lambda name, done, total: progress("train", done, total))
        save_tables(tables, out)
        say(args, f"wrote {out} (body tables of {tables['meta']['rigs']} rigs: "
                  f"{', '.join(sorted(tables['plans']))})")
        return 0
    placement = train_placement(args.dataset, seed=args.seed, options=options,
                                progress=lambda name, done, total: progress("train", done,
                                                                             total))
    placement.save(out)
    say(args, f"wrote {out} ({placement.meta['n_chains']} chains of "
              f"{len(placement.meta['models'])} models)")
    return 0


def first_run_notice(args, progress=None, options=None, until: str = "bind") -> None:
    """numba compiles forcerig's kernels once; say so, and compile them as a stage of its own.

    Nothing to do where the kernels were built ahead of time with the package (the usual
    install) or numba's cache holds them. Otherwise the input is read first (``args.model``),
    so that a mistake in it is reported before the half minute of compiling, not after.
    With ``progress`` and ``options``, the kernels are compiled by running the stages up to
    ``until`` (``field``, ``skeleton`` or ``bind``) on a small capsule, each reported as
    ``compile: STAGE``, so that the half minute of compiling shows progress instead of
    silence. The rig itself is not affected.
    """
    skip = ()
    if resolve_backend(getattr(args, "backend", DEFAULT_BACKEND)) != "octree":
        skip += ("octree",)
    else:
        skip += ("embree",)
    if not getattr(args, "picture", None) and args.command != "demo":
        skip += ("render",)
    if compiled.cache_is_warm(skip):
        return
    model = getattr(args, "model", None)
    if model is not None:
        # Every mistake in the input is found before the kernels compile: reading the mesh
        # compiles only the few kernels that parse it (a second), the rest take half a minute.
        load(model)
    if getattr(args, "quiet", False):
        return
    print("forcerig: first run: compiling forcerig's numba kernels once (up to half a minute); "
          "later runs load them from the cache", file=sys.stderr)
    if progress is not None and options is not None:
        _compile_kernels(options, progress, until)


def _compile_kernels(options, progress, until: str) -> None:
    import trimesh  # start-up time: trimesh loads only when there are kernels to compile

    def report(stage, done, total):
        progress(f"compile: {stage}", done, total)

    capsule = trimesh.creation.capsule(height=1.0, radius=0.3, count=[8, 8])
    small = dataclasses.replace(options, voxel_size=1.0 / 16.0)
    try:
        if until == "bind":
            rig(capsule, options=small, progress=report, allow_single_joint=True)
        elif until == "skeleton":
            skeleton_with(capsule, small, report)
        else:
            field_with(capsule, small, report)
    except ForcerigError:
        pass  # the real run reports its own errors; this one only compiles


COMMANDS = {
    "animate": cmd_animate,
    "clips": cmd_clips,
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
