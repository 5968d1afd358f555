"""The command line's parser: every command and option, and the flags errors are named by."""

from __future__ import annotations

import argparse
import os

from ..core.defaults import DEFAULT_FORMAT, FORMATS
from .terminal import EXIT_USAGE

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


def error_text(exc) -> str:
    """The one line the CLI prints for a ForcerigError: options named by their flags, control
    characters escaped."""
    import re

    from ..core.errors import OptionError, one_line, quote_name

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


def _add_pipeline_options(parser: argparse.ArgumentParser, *, skeleton: bool = True,
                          binding: bool = False) -> None:
    from ..core.defaults import (DEFAULT_BACKEND, DEFAULT_MAX_REFINEMENT, DEFAULT_MEMORY_LIMIT,
                                 DEFAULT_METHOD, DEFAULT_PLACEMENT, DEFAULT_VOXEL_SIZE,
                                 MAX_REFINEMENTS, METHODS)
    from ..field.directions import DEFAULT_DIRECTIONS, DEFAULT_N_RAYS, DIRECTION_SETS
    from ..field.rays import BACKENDS, DEFAULT_OCTREE_LEVEL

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
    from ..core.defaults import (BINDINGS, DEFAULT_BINDING, DEFAULT_JOINTS_PER_VERTEX, DISTANCES,
                                 TARGETS, WEIGHTINGS)

    parser.add_argument("--binding", choices=BINDINGS, default=None, metavar="BINDING",
                        help="how skin vertices are bound to joints: rigid or smooth (the "
                             "paper's), or WEIGHTING-DISTANCE-TARGET with WEIGHTING one of "
                             f"{'|'.join(WEIGHTINGS)}, DISTANCE {'|'.join(DISTANCES)}, TARGET "
                             f"{'|'.join(TARGETS)} (default: {DEFAULT_BINDING}"
                             + ("; smooth with --method paper)" if method_note else ")"))
    parser.add_argument("--joints-per-vertex", type=int, default=DEFAULT_JOINTS_PER_VERTEX,
                        help="S, joints each vertex is bound to; 1 is rigid (default: %(default)s)")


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


class OneLineParser(argparse.ArgumentParser):
    """argparse's parser, but a usage mistake is one line, ``forcerig: error: ...``, status 2,
    like every other error (argparse prints the whole usage first)."""

    def error(self, message):
        from ..core.errors import one_line

        self.exit(EXIT_USAGE, f"forcerig: error: {one_line(message)} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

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
