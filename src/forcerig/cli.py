"""The ``forcerig`` command line: parses options, calls the library, prints. Nothing else.

Errors caused by the user's input (a :class:`~forcerig.errors.ForcerigError`) are printed as one
line, ``forcerig: error: ...``, and the process exits with status 2.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

EXIT_USAGE = 2


class TerminalProgress:
    """One status line per stage on stderr, redrawn in place when stderr is a terminal."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self._last = ""
        self._shown = 0.0

    def __call__(self, stage: str, done: int, total: int):
        if not self.enabled:
            return
        if self.tty:
            now = time.perf_counter()
            if done < total and now - self._shown < 0.1:
                return
            self._shown = now
            percent = 100.0 * done / total if total else 100.0
            sys.stderr.write(f"\r  {stage:<10} {percent:5.1f}%")
            if done >= total:
                sys.stderr.write("\n")
            sys.stderr.flush()
        elif done >= total and stage != self._last:
            sys.stderr.write(f"  {stage} done\n")
        self._last = stage


def _add_pipeline_options(parser: argparse.ArgumentParser, *, skeleton: bool = True,
                          binding: bool = False) -> None:
    from .defaults import DEFAULT_VOXEL_SIZE
    from .directions import DEFAULT_DIRECTIONS, DEFAULT_N_RAYS, DIRECTION_SETS
    from .rays import BACKENDS, DEFAULT_OCTREE_LEVEL

    parser.add_argument("--voxel-size", type=float, default=DEFAULT_VOXEL_SIZE,
                        help="the paper's Voxel-Size, a fraction of the unit cube (default: %(default).5g)")
    parser.add_argument("--octree-level", type=int, default=DEFAULT_OCTREE_LEVEL,
                        help="the paper's Octree-Level, used by the octree backend (default: %(default)s)")
    parser.add_argument("--rays", type=int, default=DEFAULT_N_RAYS, dest="n_rays",
                        help="about how many ray directions per interior point (default: "
                             "%(default)s; 98 on the lattice)")
    parser.add_argument("--directions", choices=DIRECTION_SETS, default=DEFAULT_DIRECTIONS,
                        help="ray directions: lattice (steps of the voxel grid, so that points on "
                             "one grid line share their rays: several times fewer rays) or "
                             "fibonacci (exactly --rays, evenly spread) (default: %(default)s)")
    parser.add_argument("--backend", choices=BACKENDS, default="auto",
                        help="ray-casting backend; auto picks embree when installed (default: %(default)s)")
    if skeleton:
        parser.add_argument("--method", choices=("forcerig", "paper"), default="forcerig",
                            help="forcerig (the paper plus fixes for real meshes) or the paper's "
                                 "plain pipeline (default: %(default)s)")
    if binding:
        _add_binding_options(parser)
    parser.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")


def _add_binding_options(parser: argparse.ArgumentParser) -> None:
    from .defaults import (BINDINGS, DEFAULT_BINDING, DEFAULT_JOINTS_PER_VERTEX, DISTANCES,
                           TARGETS, WEIGHTINGS)

    parser.add_argument("--binding", choices=BINDINGS, default=None, metavar="BINDING",
                        help="how skin vertices are bound to joints: rigid or smooth (the "
                             "paper's), or WEIGHTING-DISTANCE-TARGET with WEIGHTING one of "
                             f"{'|'.join(WEIGHTINGS)}, DISTANCE {'|'.join(DISTANCES)}, TARGET "
                             f"{'|'.join(TARGETS)} (default: {DEFAULT_BINDING}; smooth with "
                             "--method paper)")
    parser.add_argument("--joints-per-vertex", type=int, default=DEFAULT_JOINTS_PER_VERTEX,
                        help="S, joints each vertex is bound to; 1 is rigid (default: %(default)s)")


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = argparse.ArgumentParser(
        prog="forcerig",
        description="Animation skeletons and skinned glTF rigs from triangle meshes, by the "
                    "repulsive force field method (Liu et al., Pacific Graphics 2003).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"forcerig {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    commands.required = True

    rig = commands.add_parser("rig", help="rig a mesh: skeleton + skin weights, written as glTF",
                              description="Rig MODEL and write a skinned, animated .glb (or the "
                                          "skeleton as JSON, or RigNet rig text).")
    rig.add_argument("model", help="mesh file: OBJ, PLY, STL, OFF, GLB or glTF")
    rig.add_argument("-o", "--output", help="output file (default: MODEL's name with .glb, .json or .txt)")
    rig.add_argument("--format", choices=("glb", "json", "rignet", "fbx"), default=None,
                     help="output format; fbx needs Blender (default: from the output's suffix, "
                          "else glb)")
    rig.add_argument("--picture", metavar="PNG", help="also draw the mesh and skeleton from three sides")
    _add_pipeline_options(rig, binding=True)

    batch = commands.add_parser(
        "batch", help="rig every mesh under a folder, in parallel, resumably",
        description="Rig every mesh under DIR into OUTDIR (names mirror DIR's), in worker "
                    "processes or on a Dask cluster. OUTDIR/manifest.jsonl records each model; "
                    "a second run skips models done with the same file and options. Exit "
                    "status 1 when a model failed or timed out.")
    batch.add_argument("folder", metavar="DIR", help="folder searched recursively for meshes")
    batch.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="output folder")
    batch.add_argument("--format", choices=("glb", "json", "rignet", "fbx"), default="glb",
                       help="output format of every model; fbx needs Blender")
    batch.add_argument("--jobs", type=int, default=None,
                       help="worker processes (default: the number of cores)")
    batch.add_argument("--timeout", type=float, default=None, metavar="SECONDS",
                       help="stop a model after this long and record it as timed out "
                            "(default: no limit)")
    batch.add_argument("--dask", metavar="ADDRESS",
                       help="run on the Dask scheduler at ADDRESS, or 'local' for a local "
                            "cluster of --jobs workers (needs forcerig[dask])")
    batch.add_argument("--redo", action="store_true",
                       help="rig every model again, even those the manifest has as done")
    _add_pipeline_options(batch, binding=True)

    field = commands.add_parser("field", help="compute the repulsive force field and summarise it",
                                description="Compute the repulsive force field inside MODEL "
                                            "(paper §3.1-3.2) and print a summary.")
    field.add_argument("model")
    field.add_argument("-o", "--output", metavar="FIELD.npz", help="save the field as .npz")
    _add_pipeline_options(field, skeleton=False)

    skeleton = commands.add_parser("skeleton", help="build the animation skeleton, write JSON",
                                   description="Build the skeleton of MODEL (paper §3.3) and write it as JSON.")
    skeleton.add_argument("model")
    skeleton.add_argument("-o", "--output", metavar="SKEL.json", help="output JSON (default: MODEL.skeleton.json)")
    _add_pipeline_options(skeleton)

    bind = commands.add_parser("bind", help="bind a mesh to a skeleton you already have",
                               description="Bind MODEL's skin to the skeleton in SKEL (our JSON, "
                                           "RigNet text or a skinned .glb) and write a rig.")
    bind.add_argument("model")
    bind.add_argument("--skeleton", required=True, help="skeleton file (.json, .txt RigNet, or .glb)")
    bind.add_argument("-o", "--output", help="output file (default: MODEL's name with .glb)")
    bind.add_argument("--format", choices=("glb", "json", "rignet"), default=None)
    bind.add_argument("--voxel-size", type=float, default=None,
                      help="voxel size for volume-aware binding (default: the pipeline's)")
    _add_binding_options(bind)
    bind.add_argument("-q", "--quiet", action="store_true")

    pose = commands.add_parser("pose", help="pose a rig by rotating joints, write the posed mesh",
                               description="Rotate joints of a rig written by forcerig and write "
                                           "the deformed mesh (OBJ or GLB).")
    pose.add_argument("rig", help="a .glb written by forcerig rig")
    pose.add_argument("--rotate", action="append", default=[], metavar="JOINT=AXIS:DEGREES",
                      help="rotate JOINT (name or index) about AXIS (x, y, z or ax,ay,az); repeatable")
    pose.add_argument("-o", "--output", required=True, help="posed mesh, .obj or .glb")
    pose.add_argument("-q", "--quiet", action="store_true")

    evaluate = commands.add_parser("eval", help="compare rigs with artists' rigs",
                                   description="Compare a predicted rig with a reference rig, or "
                                               "run the pipeline over a folder of rigged models.")
    evaluate.add_argument("predicted", nargs="?", help="predicted rig (.glb, .json or RigNet .txt)")
    evaluate.add_argument("reference", nargs="?", help="reference rig (.glb or RigNet .txt)")
    evaluate.add_argument("--mesh", help="the mesh both rigs belong to (default: from the rigs)")
    evaluate.add_argument("--dataset", metavar="DIR",
                          help="folder laid out like NAME.bind.obj + NAME.joints.json + NAME.skin.npz")
    evaluate.add_argument("-o", "--output", default="eval-report", help="report folder")
    _add_pipeline_options(evaluate, binding=True)

    demo = commands.add_parser("demo", help="rig a bundled model and draw it",
                               description="Rig the bundled example model, write the .glb and a PNG.")
    demo.add_argument("-o", "--output", default="out/demo", help="output folder")
    demo.add_argument("-q", "--quiet", action="store_true")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from .errors import ForcerigError

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            status = COMMANDS[args.command](args)
        except ForcerigError as exc:
            _flush_warnings(caught)
            print(f"forcerig: error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        except KeyboardInterrupt:
            print("forcerig: interrupted", file=sys.stderr)
            return 130
        _flush_warnings(caught)
    return status or 0


def _flush_warnings(caught) -> None:
    seen = set()
    for w in caught:
        text = str(w.message)
        if text not in seen and not issubclass(w.category, DeprecationWarning):
            seen.add(text)
            print(f"forcerig: warning: {text}", file=sys.stderr)
    caught.clear()


def _say(args, *lines):
    if not getattr(args, "quiet", False):
        for line in lines:
            print(line)


def _first_run_notice(args) -> None:
    """numba compiles forcerig's kernels once; say so rather than look stuck."""
    from . import compiled
    from .rays import resolve_backend

    skip = ()
    if resolve_backend(getattr(args, "backend", "auto")) != "octree":
        skip += ("octree",)
    else:
        skip += ("embree",)
    if not getattr(args, "picture", None) and args.command != "demo":
        skip += ("render",)
    if not getattr(args, "quiet", False) and not compiled.cache_is_warm(skip):
        print("forcerig: first run: compiling forcerig's numba kernels once (up to half a minute); "
              "later runs load them from the cache", file=sys.stderr)


def _pipeline_kwargs(args) -> dict:
    kwargs = {"voxel_size": args.voxel_size, "octree_level": args.octree_level,
              "n_rays": args.n_rays, "directions": args.directions, "backend": args.backend}
    if hasattr(args, "method"):
        kwargs["method"] = args.method
    if getattr(args, "binding", None) is not None:
        kwargs["binding"] = args.binding
    if hasattr(args, "joints_per_vertex"):
        kwargs["joints_per_vertex"] = args.joints_per_vertex
    return kwargs


def _timing_line(timings: dict) -> str:
    parts = [f"{name} {seconds:.3f}s" for name, seconds in timings.items()]
    return f"time:      {sum(timings.values()):.3f}s ({', '.join(parts)})"


def _check_writable(path: str) -> None:
    """Refuse an output in a missing folder before the work, not after it."""
    from .errors import OptionError

    folder = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        raise OptionError(f"cannot write {path!r}: it is a folder")
    if not os.path.isdir(folder):
        raise OptionError(f"cannot write {path!r}: folder {folder!r} does not exist")


def _output_path(model: str, output: str | None, fmt: str | None) -> tuple[str, str]:
    suffixes = {"glb": ".glb", "json": ".json", "rignet": ".txt", "fbx": ".fbx"}
    if output is None:
        fmt = fmt or "glb"
        stem = os.path.splitext(os.path.basename(model))[0]
        return stem + (".skeleton.json" if fmt == "json" else suffixes[fmt]), fmt
    _check_writable(output)
    if fmt is None:
        by_suffix = {v: k for k, v in suffixes.items()}
        fmt = by_suffix.get(os.path.splitext(output)[1].lower())
        if fmt is None:
            from .errors import OptionError

            raise OptionError(f"cannot tell the format of {output!r} from its suffix; "
                              "use .glb, .json, .txt or .fbx, or give --format")
    return output, fmt


def cmd_field(args) -> int:
    import numpy as np

    from .force import force_field

    _first_run_notice(args)
    progress = TerminalProgress(not args.quiet)
    field = force_field(args.model, voxel_size=args.voxel_size, octree_level=args.octree_level,
                        n_rays=args.n_rays, directions=args.directions, backend=args.backend,
                        progress=progress)
    grid, model = field.grid, field.model
    if args.output:
        import io

        from .export._atomic import atomic_write

        buffer = io.BytesIO()
        np.savez_compressed(
            buffer, shape=np.array(grid.shape), origin=grid.origin, voxel_size=grid.voxel_size,
            voxels=grid.voxels, points=model.to_input(grid.centers), vectors=field.vectors,
            magnitude=field.magnitude, shortest=model.length_to_input(field.shortest),
            escaped=field.escaped, scale=model.scale, offset=model.offset)
        atomic_write(args.output, [buffer.getvalue()])
    shown = field.magnitude
    _say(args,
         f"model:     {model.source}",
         f"triangles: {len(model.faces)} in {model.n_parts} part(s)"
         f" ({int((~grid.skin_faces).sum())} buried inside other parts)",
         f"grid:      {grid.shape[0]} x {grid.shape[1]} x {grid.shape[2]} at voxel size "
         f"{grid.voxel_size:.5g}",
         f"interior:  {grid.n_interior} voxels",
         f"rays:      {field.n_rays_cast} cast for {field.n_pairs} point-direction pairs "
         f"({len(field.directions)} {args.directions} directions, {field.backend}), "
         f"{field.n_escaped} escaped through holes",
         f"force:     |F| min {shown.min():.4g}, median {np.median(shown):.4g}, max {shown.max():.4g}",
         _timing_line(field.timings))
    if args.output:
        _say(args, f"wrote:     {args.output}")
    return 0


def cmd_skeleton(args) -> int:
    from .export.skeleton_json import write_skeleton_json
    from .force import force_field
    from .pipeline import make_options
    from .skeleton import skeletonize

    _first_run_notice(args)
    options = make_options(**{k: v for k, v in _pipeline_kwargs(args).items()})
    output = args.output or os.path.splitext(os.path.basename(args.model))[0] + ".skeleton.json"
    _check_writable(output)
    progress = TerminalProgress(not args.quiet)
    field = force_field(args.model, voxel_size=options.voxel_size,
                        octree_level=options.octree_level, n_rays=options.n_rays,
                        directions=options.directions, backend=options.backend,
                        progress=progress)
    clock = time.perf_counter()
    skeleton = skeletonize(field, options.skeleton)
    timings = dict(field.timings, skeleton=time.perf_counter() - clock)
    write_skeleton_json(skeleton, output, options=options)
    _say(args, f"model:     {field.model.source}",
         f"skeleton:  {skeleton.n_joints} joints, {len(skeleton.bones)} bones, "
         f"{_count_leaves(skeleton)} limb ends",
         _timing_line(timings), f"wrote:     {output}")
    return 0


def _count_leaves(skeleton) -> int:
    return sum(1 for kids in skeleton.children if not kids)


def cmd_rig(args) -> int:
    from .export import write
    from .pipeline import rig

    output, fmt = _output_path(args.model, args.output, args.format)
    if fmt == "fbx":  # find Blender before the work, not after it
        from .export.fbx import find_blender

        find_blender()
    _first_run_notice(args)
    result = rig(args.model, progress=TerminalProgress(not args.quiet), **_pipeline_kwargs(args))
    write(result, output, format=fmt)
    if args.picture:
        _draw(result, args.picture)
    _summarise_rig(args, result, output)
    if args.picture:
        _say(args, f"picture:   {args.picture}")
    return 0


def _summarise_rig(args, result, output):
    skeleton = result.skeleton
    _say(args, f"model:     {result.model.source} ({len(result.model.input_faces)} triangles, "
               f"{result.model.n_parts} part(s))",
         f"skeleton:  {skeleton.n_joints} joints, {len(skeleton.bones)} bones, "
         f"{_count_leaves(skeleton)} limb ends",
         f"binding:   {result.binding.method}, {result.binding.joints.shape[1]} joints per vertex",
         _timing_line(result.timings), f"wrote:     {output}")


def _draw(result, path):
    from .render import render_rig

    render_rig(path, result.model.input_vertices, result.model.input_faces,
               skeletons=[(result.skeleton, "tab:red", "forcerig")],
               views=("front", "side", "top"), title=os.path.basename(result.model.source))


def cmd_bind(args) -> int:
    from .export import read_skeleton, write
    from .model import load
    from .pipeline import Rig, make_options
    from .skinning import bind

    output, fmt = _output_path(args.model, args.output, args.format)
    model = load(args.model)
    skeleton = read_skeleton(args.skeleton, model=model)
    kwargs = {"joints_per_vertex": args.joints_per_vertex}
    if args.binding is not None:
        kwargs["binding"] = args.binding
    if args.voxel_size is not None:
        kwargs["voxel_size"] = args.voxel_size
    options = make_options(**kwargs)
    clock = time.perf_counter()
    binding = bind(model, skeleton, method=options.binding,
                   joints_per_vertex=options.joints_per_vertex, voxel_size=options.voxel_size)
    result = Rig(model=model, skeleton=skeleton, binding=binding, options=options,
                 timings={"bind": time.perf_counter() - clock})
    write(result, output, format=fmt)
    _summarise_rig(args, result, output)
    return 0


def cmd_pose(args) -> int:
    from .export import write_posed
    from .export.gltf import read_glb
    from .posing import parse_rotation, pose

    _check_writable(args.output)
    rotations = {}
    for text in args.rotate:
        joint, matrix = parse_rotation(text)
        # A joint rotated twice turns by the first rotation, then the second.
        rotations[joint] = matrix @ rotations[joint] if joint in rotations else matrix
    rig = read_glb(args.rig)
    vertices = pose(rig, rotations)
    write_posed(args.output, vertices, rig.model.input_faces, model=rig.model)
    _say(args, f"posed:     {len(rotations)} joint(s) of {rig.skeleton.n_joints}",
         f"wrote:     {args.output}")
    return 0


def cmd_eval(args) -> int:
    from . import evaluate
    from .errors import OptionError

    if args.dataset:
        _first_run_notice(args)
        report = evaluate.evaluate_dataset(args.dataset, args.output,
                                           progress=TerminalProgress(not args.quiet),
                                           **_pipeline_kwargs(args))
        _say(args, evaluate.summary_text(report),
             f"wrote:     {os.path.join(args.output, 'report.md')} (+ report.json, pictures)")
        return 0
    if not (args.predicted and args.reference):
        raise OptionError("give PREDICTED and REFERENCE rigs, or --dataset DIR")
    metrics = evaluate.evaluate_files(args.predicted, args.reference, mesh=args.mesh)
    for name, value in metrics.items():
        _say(args, f"{name:<22} {value:.4f}" if isinstance(value, float) else f"{name:<22} {value}")
    return 0


def cmd_demo(args) -> int:
    from .examples import DEMO_MODEL
    from .export import write
    from .pipeline import rig

    _first_run_notice(args)
    os.makedirs(args.output, exist_ok=True)
    result = rig(DEMO_MODEL, progress=TerminalProgress(not args.quiet))
    stem = os.path.join(args.output, os.path.splitext(os.path.basename(DEMO_MODEL))[0])
    write(result, stem + ".glb")
    _draw(result, stem + ".png")
    _summarise_rig(args, result, stem + ".glb")
    _say(args, f"picture:   {stem}.png",
         "open the .glb in any glTF viewer (or Blender: File > Import > glTF) to see it move")
    return 0


def cmd_batch(args) -> int:
    from . import batch

    paths = batch.find_meshes(args.folder, exclude=args.output)
    if not paths:
        from .errors import InputError

        raise InputError("holds no mesh file (OBJ, PLY, STL, OFF, GLB or glTF)", args.folder)
    run = batch.rig_many(paths, args.output, root=args.folder, format=args.format,
                         jobs=args.jobs, timeout=args.timeout, dask=args.dask,
                         resume=not args.redo, **_pipeline_kwargs(args))
    _first_run_notice(args)
    counts = batch.report(run, quiet=args.quiet)
    return 1 if counts["failed"] or counts["timeout"] else 0


COMMANDS = {
    "rig": cmd_rig,
    "batch": cmd_batch,
    "field": cmd_field,
    "skeleton": cmd_skeleton,
    "bind": cmd_bind,
    "pose": cmd_pose,
    "eval": cmd_eval,
    "demo": cmd_demo,
}

if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
