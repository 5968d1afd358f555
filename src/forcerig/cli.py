"""The ``forcerig`` command line: parses options, calls the library, prints. Nothing else.

Errors caused by the user's input (a :class:`~forcerig.errors.ForcerigError`) are printed as one
line, ``forcerig: error: ...``, and the process exits with status 2.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
import warnings

from .defaults import DEFAULT_FORMAT, FORMATS

EXIT_USAGE = 2
EXIT_TERMINATED = 128 + signal.SIGTERM

#: The flag the user typed for each option's Python name, so that errors speak the user's words.
FLAGS = {
    "voxel_size": "--voxel-size",
    "octree_level": "--octree-level",
    "n_rays": "--rays",
    "directions": "--directions",
    "backend": "--backend",
    "method": "--method",
    "binding": "--binding",
    "joints_per_vertex": "--joints-per-vertex",
    "allow_single_joint=True": "--allow-single-joint",
    "memory_limit": "--memory-limit",
    "placement": "--placement",
}


class TerminalProgress:
    """Progress on stderr: a bar redrawn in place on a terminal, else one line per stage.

    Stages are reported as ``(stage, done, total)``; a stage starts at ``done == 0`` (or at
    its first report) and ends at ``done >= total``. Off a terminal (a log, a pipe, a batch
    job) each stage gets one line when it starts, so a log shows what is running even while
    one stage takes long.
    """

    WIDTH = 24

    def __init__(self, enabled: bool, stream=None):
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self._stage = None
        self._started = 0.0
        self._shown = 0.0

    def __call__(self, stage: str, done: int, total: int):
        if not self.enabled:
            return
        now = time.perf_counter()
        new = stage != self._stage
        if new:
            self._stage, self._started = stage, now
            if not self.tty:
                self.stream.write(f"  {stage} ...\n")
                self.stream.flush()
        if not self.tty:
            return
        finished = done >= total
        if not (new or finished) and now - self._shown < 0.1:
            return  # redraw at most ten times a second
        self._shown = now
        share = min(done / total, 1.0) if total else 1.0
        filled = int(round(share * self.WIDTH))
        bar = "#" * filled + "-" * (self.WIDTH - filled)
        self.stream.write(f"\r  {stage:<14} [{bar}] {100 * share:5.1f}% {now - self._started:6.1f}s")
        if finished:
            self.stream.write("\n")
            self._stage = None
        self.stream.flush()

    def stage(self, name: str):
        """A block of work reported as one stage (the CLI's own: ``write``, ``picture``)."""
        import contextlib

        @contextlib.contextmanager
        def block():
            self(name, 0, 1)
            yield
            self(name, 1, 1)

        return block()


def _add_pipeline_options(parser: argparse.ArgumentParser, *, skeleton: bool = True,
                          binding: bool = False) -> None:
    from .defaults import (DEFAULT_BACKEND, DEFAULT_MAX_REFINEMENT, DEFAULT_MEMORY_LIMIT,
                           DEFAULT_METHOD, DEFAULT_PLACEMENT, DEFAULT_VOXEL_SIZE, MAX_REFINEMENTS,
                           METHODS)
    from .directions import DEFAULT_DIRECTIONS, DEFAULT_N_RAYS, DIRECTION_SETS
    from .rays import BACKENDS, DEFAULT_OCTREE_LEVEL

    parser.add_argument("--voxel-size", type=float, default=DEFAULT_VOXEL_SIZE,
                        help="the paper's Voxel-Size, a fraction of the unit cube (default: %(default).5g)")
    parser.add_argument("--memory-limit", default=f"{DEFAULT_MEMORY_LIMIT / 2**30:g}GiB",
                        metavar="SIZE",
                        help="memory budget, in bytes or as 500MB, 4GiB...: a voxel size whose "
                             "estimated peak memory exceeds it is refused before the work, "
                             "naming the smallest that fits (default: %(default)s)")
    parser.add_argument("--octree-level", type=int, default=DEFAULT_OCTREE_LEVEL,
                        help="the paper's Octree-Level, used by the octree backend (default: %(default)s)")
    parser.add_argument("--max-refinement", type=int, choices=MAX_REFINEMENTS, default=None,
                        help="parts thinner than --voxel-size (fingers, thin legs) are voxelised "
                             "again up to this many times finer, in local grids, to get joints; "
                             f"1 turns it off (default: {DEFAULT_MAX_REFINEMENT}, 1 with --method "
                             "paper; chosen from the speed and memory a region costs, not from "
                             "scores)")
    parser.add_argument("--rays", type=int, default=DEFAULT_N_RAYS, dest="n_rays",
                        help="about how many ray directions per interior point (default: "
                             "%(default)s; 98 on the lattice)")
    parser.add_argument("--directions", choices=DIRECTION_SETS, default=DEFAULT_DIRECTIONS,
                        help="ray directions: lattice (steps of the voxel grid, so that points on "
                             "one grid line share their rays: several times fewer rays) or "
                             "fibonacci (exactly --rays, evenly spread) (default: %(default)s)")
    parser.add_argument("--backend", choices=BACKENDS, default=DEFAULT_BACKEND,
                        help="ray-casting backend; auto picks embree when installed (default: %(default)s)")
    if skeleton:
        parser.add_argument("--method", choices=METHODS, default=DEFAULT_METHOD,
                            help="forcerig (the paper plus fixes for real meshes) or the paper's "
                                 "plain pipeline (default: %(default)s)")
        parser.add_argument("--placement", default=DEFAULT_PLACEMENT, metavar="PLACEMENT",
                            help="how joints are placed along the skeleton's curves: rules, "
                                 "even (every 4 voxels), learned (the model shipped, trained on "
                                 "62 artists' rigs) or a file written by forcerig train "
                                 "(default: %(default)s)")
    if binding:
        _add_binding_options(parser)
    parser.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")


def _add_single_joint_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--allow-single-joint", action="store_true",
                        help="write the rig even when its skeleton has a single joint (no bone "
                             "to pose); without it such a run fails with exit status 2, names a "
                             "voxel size measured to work, and writes nothing")


def _add_binding_options(parser: argparse.ArgumentParser, *, method_note: bool = True) -> None:
    from .defaults import (BINDINGS, DEFAULT_BINDING, DEFAULT_JOINTS_PER_VERTEX, DISTANCES,
                           TARGETS, WEIGHTINGS)

    parser.add_argument("--binding", choices=BINDINGS, default=None, metavar="BINDING",
                        help="how skin vertices are bound to joints: rigid or smooth (the "
                             "paper's), or WEIGHTING-DISTANCE-TARGET with WEIGHTING one of "
                             f"{'|'.join(WEIGHTINGS)}, DISTANCE {'|'.join(DISTANCES)}, TARGET "
                             f"{'|'.join(TARGETS)} (default: {DEFAULT_BINDING}"
                             + ("; smooth with --method paper)" if method_note else ")"))
    parser.add_argument("--joints-per-vertex", type=int, default=DEFAULT_JOINTS_PER_VERTEX,
                        help="S, joints each vertex is bound to; 1 is rigid (default: %(default)s)")


class OneLineParser(argparse.ArgumentParser):
    """argparse's parser, but a usage mistake is one line, ``forcerig: error: ...``, status 2,
    like every other error (argparse prints the whole usage first)."""

    def error(self, message):
        from .errors import one_line

        self.exit(EXIT_USAGE, f"forcerig: error: {one_line(message)} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = OneLineParser(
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
                                          "skeleton as JSON, or RigNet rig text). Every output "
                                          "location is checked before the work starts; an "
                                          "input file is never overwritten.")
    rig.add_argument("model", help="mesh file: OBJ, PLY, STL, OFF, GLB or glTF")
    rig.add_argument("-o", "--output", metavar="OUT",
                     help="output file; its suffix gives the format: .glb, .json, .txt or .fbx "
                          "(default: in the current folder, MODEL's name with .glb, "
                          ".skeleton.json for --format json, .txt for --format rignet; "
                          "NAME.rig.glb if that would be MODEL itself)")
    rig.add_argument("--format", choices=tuple(FORMATS), default=None,
                     help="glb: skinned, animated glTF binary; json: the skeleton as JSON; "
                          "rignet: RigNet rig text; fbx: binary FBX, written through Blender "
                          "(default: from -o's suffix, else glb; with -o the suffix must match)")
    rig.add_argument("--picture", metavar="PNG",
                     help="also draw the mesh and skeleton from three sides into this .png file")
    _add_view_options(rig)
    _add_pipeline_options(rig, binding=True)
    _add_single_joint_option(rig)

    batch = commands.add_parser(
        "batch", help="rig every mesh under a folder, in parallel, resumably",
        description="Rig every mesh under DIR into OUTDIR (names mirror DIR's), in worker "
                    "processes or on a Dask cluster. OUTDIR/manifest.jsonl records each model; "
                    "a second run skips models done with the same file and options. Exit "
                    "status 1 when a model failed or timed out.")
    batch.add_argument("folder", metavar="DIR", help="folder searched recursively for meshes")
    batch.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="output folder")
    batch.add_argument("--format", choices=tuple(FORMATS), default=DEFAULT_FORMAT,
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
    batch.add_argument("--allow-single-joint", action="store_true",
                       help="write rigs whose skeleton has a single joint (no bone to pose) "
                            "too; without it such a model is recorded as failed, with a voxel "
                            "size measured to work")

    field = commands.add_parser("field", help="compute the repulsive force field and summarise it",
                                description="Compute the repulsive force field inside MODEL "
                                            "(paper §3.1-3.2) and print a summary.")
    field.add_argument("model", help="mesh file: OBJ, PLY, STL, OFF, GLB or glTF")
    field.add_argument("-o", "--output", metavar="FIELD.npz",
                       help="also save the field as a .npz file (default: save nothing)")
    _add_pipeline_options(field, skeleton=False)

    skeleton = commands.add_parser("skeleton", help="build the animation skeleton, write JSON",
                                   description="Build the skeleton of MODEL (paper §3.3) and write it as JSON.")
    skeleton.add_argument("model", help="mesh file: OBJ, PLY, STL, OFF, GLB or glTF")
    skeleton.add_argument("-o", "--output", metavar="SKEL.json",
                          help="output .json file (default: in the current folder, MODEL's name "
                               "with .skeleton.json)")
    _add_pipeline_options(skeleton)
    _add_single_joint_option(skeleton)

    bind = commands.add_parser("bind", help="bind a mesh to a skeleton you already have",
                               description="Bind MODEL's skin to the skeleton in SKEL (our JSON, "
                                           "RigNet text or a skinned .glb) and write a rig.")
    bind.add_argument("model", help="mesh file: OBJ, PLY, STL, OFF, GLB or glTF")
    bind.add_argument("--skeleton", required=True, metavar="SKEL",
                      help="skeleton file (.json, .txt RigNet, or .glb)")
    bind.add_argument("-o", "--output", metavar="OUT",
                      help="output file; its suffix gives the format: .glb, .json or .txt "
                           "(default: in the current folder, MODEL's name with .glb, "
                           ".skeleton.json for --format json, .txt for --format rignet; "
                           "NAME.rig.glb if that would be an input)")
    bind.add_argument("--format", choices=("glb", "json", "rignet"), default=None,
                      help="glb: skinned, animated glTF binary; json: the skeleton as JSON; "
                           "rignet: RigNet rig text (default: from -o's suffix, else glb; with "
                           "-o the suffix must match)")
    bind.add_argument("--voxel-size", type=float, default=None,
                      help="voxel size of the volume-aware bindings, a fraction of the unit "
                           "cube (default: the pipeline's)")
    _add_binding_options(bind, method_note=False)
    bind.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")

    pose = commands.add_parser("pose", help="pose a rig by rotating joints, write the posed mesh",
                               description="Rotate joints of a rig written by forcerig and write "
                                           "the deformed mesh (OBJ or GLB).")
    pose.add_argument("rig", help="a .glb written by forcerig rig")
    pose.add_argument("--rotate", action="append", default=[], metavar="JOINT=AXIS:DEGREES",
                      help="rotate JOINT (name or index) by DEGREES, right-handed, about AXIS "
                           "(x, y, z, -x, ... or ax,ay,az) through the joint's rest position; "
                           "the axis is in the mesh's own coordinates in the rest (bind) pose, "
                           "and the rotation is carried along by the joint's parents' "
                           "rotations; repeatable")
    pose.add_argument("-o", "--output", required=True, metavar="OUT",
                      help="posed mesh, .obj or .glb")
    pose.add_argument("--picture", metavar="PNG",
                      help="also draw the posed mesh and skeleton into this .png file")
    pose.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")

    evaluate = commands.add_parser("eval", help="compare rigs with artists' rigs",
                                   description="Compare a predicted rig with a reference rig, or "
                                               "run the pipeline over a folder of rigged models.")
    evaluate.add_argument("predicted", nargs="?", help="predicted rig (.glb, .json or RigNet .txt)")
    evaluate.add_argument("reference", nargs="?", help="reference rig (.glb or RigNet .txt)")
    evaluate.add_argument("--mesh", help="the mesh both rigs belong to (default: from the rigs)")
    evaluate.add_argument("--dataset", metavar="DIR",
                          help="folder laid out like NAME.bind.obj + NAME.joints.json + NAME.skin.npz")
    evaluate.add_argument("-o", "--output", default="eval-report", metavar="DIR",
                          help="report folder of --dataset, created if missing "
                               "(default: %(default)s)")
    _add_pipeline_options(evaluate, binding=True)

    _add_view_command(commands)

    train = commands.add_parser("train", help="train a joint placement on artists' rigs",
                                description="Learn from the artist rigs in DIR (laid out like "
                                            "NAME.bind.obj + NAME.joints.json + NAME.skin.npz) "
                                            "which chains of the skeleton get joints, how many "
                                            "and where, and write a placement file for "
                                            "forcerig rig --placement. Needs scikit-learn "
                                            "(pip install 'forcerig[train]').")
    train.add_argument("dataset", nargs="+", metavar="DIR", help="folder(s) of artist rigs")
    train.add_argument("-o", "--output", required=True, metavar="PLACEMENT",
                       help="placement file to write (.json)")
    train.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    _add_pipeline_options(train, skeleton=False)

    demo = commands.add_parser("demo", help="rig a bundled model and draw it",
                               description="Rig the bundled example model, write the .glb, a PNG "
                                           "and the viewer page.")
    demo.add_argument("-o", "--output", default=os.path.join("out", "demo"), metavar="DIR",
                      help="output folder, created if missing (default: %(default)s)")
    demo.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    return parser


class Terminated(BaseException):
    """SIGTERM arrived (``timeout``, a batch scheduler): unwinds like Ctrl-C, so that a file
    being written is removed rather than left behind as a temporary file."""


def _on_sigterm(signum, frame):
    raise Terminated()


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from .errors import ForcerigError

    previous = None
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread: leave signals alone
        pass
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                status = COMMANDS[args.command](args)
            except ForcerigError as exc:
                _flush_warnings(caught)
                print(f"forcerig: error: {error_text(exc)}", file=sys.stderr)
                return EXIT_USAGE
            except KeyboardInterrupt:
                print("forcerig: interrupted", file=sys.stderr)
                return 130
            except Terminated:
                print("forcerig: terminated", file=sys.stderr)
                return EXIT_TERMINATED
            _flush_warnings(caught)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    return status or 0


def error_text(exc) -> str:
    """The one line the CLI prints for a ForcerigError: options named by their flags, control
    characters escaped."""
    import re

    from .errors import OptionError, one_line, quote_name

    message = str(exc)
    if isinstance(exc, OptionError):
        if exc.option in FLAGS and exc.problem:
            message = f"{FLAGS[exc.option]} {exc.problem}"
            if exc.source:
                message = f"{quote_name(exc.source)}: {message}"
        else:
            body = re.sub(r"(?<![\w-])(" + "|".join(re.escape(k) for k in FLAGS) + r")(?![\w-])",
                          lambda m: FLAGS[m.group(1)], exc.message)
            message = f"{quote_name(exc.source)}: {body}" if exc.source else body
    return one_line(message)


def _flush_warnings(caught) -> None:
    from .errors import one_line

    seen = set()
    for w in caught:
        text = one_line(str(w.message))
        if text not in seen and not issubclass(w.category, DeprecationWarning):
            seen.add(text)
            print(f"forcerig: warning: {text}", file=sys.stderr)
    caught.clear()


def _say(args, *lines):
    if not getattr(args, "quiet", False):
        for line in lines:
            print(line)


def _name(path) -> str:
    """A file name for a summary line: as given, quoted if it holds a control character."""
    from .errors import quote_name

    return quote_name(path)


def _first_run_notice(args, progress=None, options=None, until: str = "bind") -> None:
    """numba compiles forcerig's kernels once; say so, and compile them as a stage of its own.

    With ``progress`` and ``options``, the kernels are compiled by running the stages up to
    ``until`` (``field``, ``skeleton`` or ``bind``) on a small capsule, each reported as
    ``compile: STAGE``, so that the half minute of compiling shows progress instead of
    silence. The rig itself is not affected.
    """
    from . import compiled
    from .defaults import DEFAULT_BACKEND
    from .rays import resolve_backend

    skip = ()
    if resolve_backend(getattr(args, "backend", DEFAULT_BACKEND)) != "octree":
        skip += ("octree",)
    else:
        skip += ("embree",)
    if not getattr(args, "picture", None) and args.command != "demo":
        skip += ("render",)
    if getattr(args, "quiet", False) or compiled.cache_is_warm(skip):
        return
    print("forcerig: first run: compiling forcerig's numba kernels once (up to half a minute); "
          "later runs load them from the cache", file=sys.stderr)
    if progress is not None and options is not None:
        _compile_kernels(options, progress, until)


def _compile_kernels(options, progress, until: str) -> None:
    import dataclasses

    import trimesh

    from .errors import ForcerigError
    from .pipeline import field_with, rig, skeleton_with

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


def _pipeline_kwargs(args) -> dict:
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


def _options(args, kwargs=None):
    """Every option checked at once, before any file is read or any work done."""
    from .pipeline import make_options

    options = make_options(**(_pipeline_kwargs(args) if kwargs is None else kwargs))
    if hasattr(args, "backend"):
        from .rays import resolve_backend

        resolve_backend(options.backend)  # a backend that is not installed, before the work
    from .defaults import PLACEMENTS

    if options.skeleton.placement not in PLACEMENTS:
        from .placement import load_placement

        load_placement(options.skeleton.placement)  # a missing or bad file, before the work
    return options


def _timing_line(timings: dict) -> str:
    parts = [f"{name} {seconds:.3f}s" for name, seconds in timings.items()]
    return f"time:      {sum(timings.values()):.3f}s ({', '.join(parts)})"


def _check_output(path, *, inputs=(), suffixes=None, what="output", flag="-o"):
    from .export.atomic import check_output

    return check_output(path, inputs=[p for p in inputs if p], suffixes=suffixes, what=what,
                        flag=flag)


_FORMAT_NAMES = {"glb": "a glTF binary", "json": "skeleton JSON", "rignet": "RigNet text",
                 "fbx": "binary FBX"}


def _output_path(model: str, output: str | None, fmt: str | None, *,
                 inputs=()) -> tuple[str, str]:
    """The rig's output file and format, checked before the work.

    With no ``-o`` the output goes to the current folder under MODEL's name; if that is one
    of the inputs (``forcerig rig fox.glb`` beside fox.glb) it becomes ``NAME.rig.glb`` and the
    user is told. An explicit ``-o`` must have the suffix of ``--format`` and may not be an
    input.
    """
    from .errors import OutputError, quote_name

    inputs = [model, *inputs]
    if output is None:
        fmt = fmt or DEFAULT_FORMAT
        stem = os.path.splitext(os.path.basename(model))[0]
        suffix = ".skeleton.json" if fmt == "json" else FORMATS[fmt]
        output = stem + suffix
        from .export.atomic import same_file

        clash = next((p for p in inputs if p and same_file(output, p)), None)
        if clash is not None:
            chosen = stem + ".rig" + suffix
            print(f"forcerig: writing {quote_name(chosen)}: the default name "
                  f"{quote_name(output)} is the input {quote_name(clash)}, which forcerig "
                  "never overwrites", file=sys.stderr)
            output = chosen
        return _check_output(output, inputs=inputs, suffixes=(FORMATS[fmt],)), fmt
    _check_output(output, inputs=inputs)  # where it goes first, then what it is called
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


def _check_picture(path, inputs, output) -> str:
    from .errors import OutputError, quote_name
    from .export.atomic import same_file

    picture = _check_output(path, inputs=inputs, suffixes=(".png",), what="picture",
                            flag="--picture")
    if output is not None and same_file(picture, output):
        raise OutputError(f"cannot write the picture {quote_name(picture)} (--picture): it is "
                          "also the rig's output (-o); give it its own name")
    return picture


def _unusable_check(args, result, progress) -> None:
    """Refuse a one-joint rig unless --allow-single-joint (then say what it is)."""
    from .pipeline import check_usable, is_usable

    if getattr(args, "allow_single_joint", False):
        if not is_usable(result.skeleton):
            warnings.warn(f"the skeleton has {result.skeleton.n_joints} joint(s) and no bone; "
                          "written because of --allow-single-joint", stacklevel=2)
        return
    check_usable(result, progress=progress, flag="--allow-single-joint",
                 voxel_flag="--voxel-size")


def cmd_field(args) -> int:
    import numpy as np

    from .pipeline import field_with

    options = _options(args)
    if args.output:
        _check_output(args.output, inputs=[args.model], suffixes=(".npz",))
    progress = TerminalProgress(not args.quiet)
    _first_run_notice(args, progress, options, until="field")
    field = field_with(args.model, options, progress)
    grid, model = field.grid, field.model
    if args.output:
        import io

        from .export.atomic import atomic_write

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
    _say(args,
         f"model:     {_name(model.source)}",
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
        _say(args, f"wrote:     {_name(args.output)}")
    return 0


def cmd_skeleton(args) -> int:
    from .export.skeleton_json import write_skeleton_json
    from .pipeline import skeleton_with

    options = _options(args)
    if args.output:
        output = _check_output(args.output, inputs=[args.model], suffixes=(".json",))
    else:
        output, _ = _output_path(args.model, None, "json")
    progress = TerminalProgress(not args.quiet)
    _first_run_notice(args, progress, options, until="skeleton")
    result = skeleton_with(args.model, options, progress)
    _unusable_check(args, result, progress)
    skeleton = result.skeleton
    with progress.stage("write"):
        write_skeleton_json(skeleton, output, options=options)
    _say(args, f"model:     {_name(result.model.source)}",
         f"skeleton:  {skeleton.n_joints} joints, {len(skeleton.bones)} bones, "
         f"{_count_leaves(skeleton)} limb ends",
         _timing_line(result.timings), f"wrote:     {_name(output)}")
    return 0


def _count_leaves(skeleton) -> int:
    return sum(1 for kids in skeleton.children if not kids)


def cmd_rig(args) -> int:
    from .export import write
    from .pipeline import rig

    options = _options(args)
    output, fmt = _output_path(args.model, args.output, args.format)
    picture = _check_picture(args.picture, [args.model], output) if args.picture else None
    page = _check_view_options(args, output, fmt)
    if fmt == "fbx":  # find Blender before the work, not after it
        from .export.fbx import find_blender

        find_blender()
    progress = TerminalProgress(not args.quiet)
    _first_run_notice(args, progress, options)
    result = rig(args.model, options=options, progress=progress, allow_single_joint=True)
    _unusable_check(args, result, progress)
    weights = _weights_of(result, args.weights)
    drawn = None
    if picture:
        # Drawn before the rig is written: a picture that fails leaves no rig behind either.
        with progress.stage("picture"):
            drawn = _draw(result, weights=weights)
    with progress.stage("write"):
        write(result, output, format=fmt)
        if drawn is not None:
            from .export.atomic import atomic_write

            atomic_write(picture, [drawn])
    _summarise_rig(args, result, output)
    if picture:
        _say(args, f"picture:   {_name(picture)}")
    if page:
        _write_view(args, output, page)
    return 0


def _summarise_rig(args, result, output):
    skeleton = result.skeleton
    _say(args, f"model:     {_name(result.model.source)} ({len(result.model.input_faces)} triangles, "
               f"{result.model.n_parts} part(s))",
         f"skeleton:  {skeleton.n_joints} joints, {len(skeleton.bones)} bones, "
         f"{_count_leaves(skeleton)} limb ends",
         f"binding:   {result.binding.method}, {result.binding.joints.shape[1]} joints per vertex",
         _timing_line(result.timings), f"wrote:     {_name(output)}")


def _draw(result, *, weights=None, vertices=None, skeleton=None, title=None) -> bytes:
    """The PNG of the mesh and its skeleton from three sides, following the model's facing."""
    import io

    from .render import facing, render_rig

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


def _check_folder(folder: str, what: str) -> None:
    """A folder the command creates if missing: it may not be a file, and the nearest folder
    that exists must be writable."""
    from .errors import OutputError, quote_name
    from .export import atomic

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


def cmd_bind(args) -> int:
    from .export import read_skeleton, write
    from .model import load
    from .pipeline import Rig
    from .skinning import bind

    kwargs = {"joints_per_vertex": args.joints_per_vertex}
    if args.binding is not None:
        kwargs["binding"] = args.binding
    if args.voxel_size is not None:
        kwargs["voxel_size"] = args.voxel_size
    options = _options(args, kwargs)
    output, fmt = _output_path(args.model, args.output, args.format, inputs=[args.skeleton])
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
    from .export import write_posed
    from .export.gltf import read_glb
    from .posing import parse_rotation, pose

    _check_output(args.output, inputs=[args.rig], suffixes=(".obj", ".glb"))
    picture = _check_picture(args.picture, [args.rig], args.output) if args.picture else None
    rotations = {}
    for text in args.rotate:
        joint, matrix = parse_rotation(text)
        # A joint rotated twice turns by the first rotation, then the second.
        rotations[joint] = matrix @ rotations[joint] if joint in rotations else matrix
    rig = read_glb(args.rig)
    vertices = pose(rig, rotations)
    write_posed(args.output, vertices, rig.model.input_faces, model=rig.model)
    _say(args, f"posed:     {len(rotations)} joint(s) of {rig.skeleton.n_joints}",
         f"wrote:     {_name(args.output)}")
    if picture:
        from .export.atomic import atomic_write

        atomic_write(picture, [_draw_posed(rig, rotations, vertices)])
        _say(args, f"picture:   {_name(picture)}")
    return 0


def cmd_eval(args) -> int:
    from . import evaluate
    from .errors import OptionError

    if args.dataset:
        _options(args)
        if not os.path.isdir(args.dataset):
            from .errors import InputError

            raise InputError("no such folder (--dataset)", args.dataset)
        _check_folder(args.output, "report folder")
        from .export.atomic import same_file

        if same_file(args.output, args.dataset):
            from .errors import OutputError, quote_name

            raise OutputError(f"cannot write the report folder {quote_name(args.output)} (-o): "
                              f"it is the --dataset folder {quote_name(args.dataset)}; give "
                              "the report a folder of its own")
        _first_run_notice(args)
        report = evaluate.evaluate_dataset(args.dataset, args.output,
                                           progress=TerminalProgress(not args.quiet),
                                           **_pipeline_kwargs(args))
        _say(args, evaluate.summary_text(report),
             f"wrote:     {_name(os.path.join(args.output, 'report.md'))} (+ report.json, pictures)")
        return 0
    if not (args.predicted and args.reference):
        raise OptionError("give PREDICTED and REFERENCE rigs, or --dataset DIR")
    metrics = evaluate.evaluate_files(args.predicted, args.reference, mesh=args.mesh)
    _say(args, *evaluate.metric_lines(metrics))
    return 0


def cmd_demo(args) -> int:
    from .examples import DEMO_MODEL
    from .export import write
    from .export.atomic import atomic_write
    from .pipeline import RigOptions, rig
    from .viewer import write_viewer

    _check_folder(args.output, "output folder")
    stem = os.path.join(args.output, os.path.splitext(os.path.basename(DEMO_MODEL))[0])
    if os.path.isdir(args.output):
        _check_output(stem + ".glb")
        _check_output(stem + ".png", what="picture")
        _check_output(stem + ".html", what="viewer page")
    progress = TerminalProgress(not args.quiet)
    _first_run_notice(args, progress, RigOptions())
    result = rig(DEMO_MODEL, progress=progress)
    with progress.stage("picture"):
        drawn = _draw(result)
    with progress.stage("write"):
        os.makedirs(args.output, exist_ok=True)
        write(result, stem + ".glb")
        atomic_write(stem + ".png", [drawn])
        write_viewer(stem + ".glb", stem + ".html")
    _summarise_rig(args, result, stem + ".glb")
    _say(args, f"picture:   {_name(stem + '.png')}",
         f"viewer:    {_name(stem + '.html')} (open it in a browser: bend joints, see the weights)",
         "or open the .glb in any glTF viewer (or Blender: File > Import > glTF) to see it move")
    return 0


# ---- the viewer page and the pictures that help judge a rig (issue 15) -----------------------


def _add_view_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--weights", metavar="JOINT",
                        help="with --picture: colour the mesh by JOINT's skin weights (name or index)")
    parser.add_argument("--view", action="store_true",
                        help="also write the viewer page (the output's name with .html) and open "
                             "it in the browser")
    parser.add_argument("--no-open", action="store_true",
                        help="with --view: write the page but do not open it")


def _add_view_command(commands) -> None:
    view = commands.add_parser("view", help="see a rig in the browser: one self-contained page",
                               description="Write a self-contained HTML page (no network needed) "
                                           "that shows RIG's mesh, skeleton, skin weights and "
                                           "animation, and open it in the default browser.")
    view.add_argument("rig", help="a skinned .glb (as forcerig rig writes)")
    view.add_argument("-o", "--output", metavar="HTML", help="the page (default: RIG with .html)")
    view.add_argument("--no-open", action="store_true", help="write the page but do not open it")
    view.add_argument("-q", "--quiet", action="store_true")


def _check_view_options(args, output: str, fmt: str) -> str | None:
    """Refuse --weights/--view misuse before the work; return the viewer page's path, if any."""
    from .errors import OptionError

    if args.weights is not None and not args.picture:
        raise OptionError("--weights colours the picture: give --picture PNG too")
    if not args.view:
        return None
    if fmt != "glb":
        raise OptionError(f"--view shows a .glb rig; the output {_name(output)} is {fmt}")
    return _check_output(os.path.splitext(output)[0] + ".html", inputs=[args.model],
                         suffixes=(".html",), what="viewer page", flag="--view")


def _weights_of(result, joint):
    """``(joint index, (n,) weights)`` of the joint named by --weights, or None."""
    if joint is None:
        return None
    from .posing import find_joint

    index = find_joint(result.skeleton, joint)
    return index, result.binding.dense(result.skeleton.n_joints)[:, index]


def _draw_posed(rig, rotations, vertices) -> bytes:
    import types

    from .posing import posed_joints

    skeleton = rig.skeleton
    posed = types.SimpleNamespace(positions=posed_joints(skeleton, rotations),
                                  bones=skeleton.bones, names=skeleton.names)
    from .posing import find_joint

    turned = ", ".join(skeleton.names[find_joint(skeleton, j)] for j in rotations)
    return _draw(rig, vertices=vertices, skeleton=posed,
          title=f"{os.path.basename(rig.model.source)} posed" + (f" ({turned})" if turned else ""))


def _write_view(args, rig_path: str, page: str | None) -> None:
    from .viewer import open_in_browser, write_viewer

    page = write_viewer(rig_path, page)
    _say(args, f"viewer:    {_name(page)}")
    if not args.no_open and not open_in_browser(page):
        _say(args, f"           (no browser to open it from here: open {_name(page)} in one)")


def cmd_view(args) -> int:
    _write_view(args, args.rig, args.output)
    return 0


def cmd_batch(args) -> int:
    from . import batch

    paths = batch.find_meshes(args.folder, exclude=args.output)
    if not paths:
        from .errors import InputError

        raise InputError("holds no mesh file (OBJ, PLY, STL, OFF, GLB or glTF)", args.folder)
    run = batch.rig_many(paths, args.output, root=args.folder, format=args.format,
                         jobs=args.jobs, timeout=args.timeout, dask=args.dask,
                         resume=not args.redo, allow_single_joint=args.allow_single_joint,
                         **_pipeline_kwargs(args))
    _first_run_notice(args)
    counts = batch.report(run, quiet=args.quiet)
    return 1 if counts["failed"] or counts["timeout"] else 0


def cmd_train(args) -> int:
    from .errors import InputError, OutputError, quote_name
    from .placement import train_placement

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
    options = _options(args)
    progress = TerminalProgress(not args.quiet)
    placement = train_placement(args.dataset, seed=args.seed, options=options,
                                progress=lambda name, done, total: progress("train", done,
                                                                             total))
    placement.save(out)
    _say(args, f"wrote {out} ({placement.meta['n_chains']} chains of "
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

if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
