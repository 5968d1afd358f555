"""forcerig's kernels compiled ahead of time: the extension module ``forcerig.core._aot``.

``setup.py`` calls :func:`build` when the package is built (``pip install .``, a wheel, an
editable install): numba's ``pycc`` compiles every kernel listed in
``src/forcerig/data/kernels.json`` for the argument types listed there, with the machine's C
compiler, into one extension module that needs neither numba nor a compiler at run time.
See ``forcerig.core.compiled`` for how calls find it and when they fall back to numba's JIT.

    python tools/build_kernels.py [--output-dir DIR]      build (default: beside the sources)
    python tools/build_kernels.py --record                run the recording workloads and add
                                                          the argument types they call the
                                                          kernels with to kernels.json
    python tools/build_kernels.py --merge DIR             add the types recorded by runs with
                                                          FORCERIG_RECORD_KERNELS=DIR (the
                                                          test suite, say)

The build takes about a minute; a kernel that does not build is left to the JIT, with a line
saying so.
"""

from __future__ import annotations

import argparse
import glob
import importlib
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.join(HERE, "..", "src")


def _compiled():
    if SOURCE not in sys.path:
        sys.path.insert(0, SOURCE)
    from forcerig.core import compiled

    return compiled


def import_kernel_modules(compiled) -> None:
    """Import every module of the package that defines kernels (filling the registry)."""
    root = os.path.dirname(compiled.PACKAGE)
    for path in compiled.numba_modules():
        name = os.path.splitext(os.path.relpath(path, root))[0].replace(os.sep, ".")
        importlib.import_module(name)


def numba_type(kind: str):
    """The numba type of a ``kernels.json`` kind (``float64[2,C,ro]``, ``int64``)."""
    import numpy as np
    from numba import types
    from numba.np import numpy_support

    if "[" in kind:
        name, rest = kind[:-1].split("[")
        parts = rest.split(",")
        return types.Array(numpy_support.from_dtype(np.dtype(name)), int(parts[0]), parts[1],
                           readonly=len(parts) > 2 and parts[2] == "ro")
    return types.boolean if kind == "bool" else getattr(types, kind)


def build(output_dir: str | None = None, verbose: bool = True) -> str:
    """Compile the kernels of ``kernels.json`` into ``forcerig.core._aot`` in ``output_dir``.

    Returns the path of the extension module written.
    """
    os.environ["FORCERIG_JIT"] = "1"  # build from the sources, never from an older module
    compiled = _compiled()
    compiled.load_numba()
    import numba.pycc.compiler as pycc_compiler
    from numba.pycc import CC

    import_kernel_modules(compiled)
    signatures = compiled.read_signatures()
    cc = CC("_aot")
    cc.output_dir = output_dir or os.path.dirname(os.path.abspath(compiled.__file__))
    # The kernel's own options where an exported function's code differs by them: nogil
    # (the ray kernels run in threads) and the error model.
    options_of = {}
    original = pycc_compiler.compile_extra

    def compile_extra(typingctx, targetctx, func, args, return_type, flags, **kwargs):
        options = options_of.get(func, {})
        flags.release_gil = bool(options.get("nogil"))
        if "error_model" in options:
            flags.error_model = options["error_model"]
        return original(typingctx, targetctx, func, args, return_type, flags, **kwargs)

    pycc_compiler.compile_extra = compile_extra
    skipped = []
    exported = 0
    for key, listed in sorted(signatures.items()):
        made = compiled.REGISTRY.get(key)
        if made is None or made.parallel:
            skipped.append(key)
            continue
        options_of[made.py_func] = made.options
        for index, kinds in enumerate(listed):
            # Compiled first by the JIT: a kernel that does not compile for these types is
            # found here, with its message, rather than failing the whole module.
            argtypes = tuple(numba_type(kind) for kind in kinds)
            try:
                made.dispatcher.compile(argtypes)
            except Exception as error:  # noqa: BLE001 - any compile error leaves it to the JIT
                skipped.append(f"{key}{kinds}: {str(error).splitlines()[0]}")
                continue
            cc.export(compiled.export_name(key, index), argtypes)(made.py_func)
            exported += 1
    namespace = {"STAMP": int(compiled.source_stamp(), 16)}
    exec("def stamp():\n    return STAMP\n", namespace)
    cc.export("stamp", ())(namespace["stamp"])
    clock = time.perf_counter()
    try:
        cc.compile()
    finally:
        pycc_compiler.compile_extra = original
    path = os.path.join(cc.output_dir, cc.output_file)
    if verbose:
        print(f"forcerig: {exported} kernel signatures compiled ahead of time into {path} "
              f"({time.perf_counter() - clock:.0f} s)")
        for key in skipped:
            print(f"forcerig: left to the JIT: {key}")
    return path


def merge(recorded: dict, compiled) -> int:
    """Add ``{key: iterable of kinds}`` to kernels.json; returns how many signatures are new."""
    current = compiled.read_signatures()
    added = 0
    for key, kinds_set in recorded.items():
        listed = current.setdefault(key, [])
        for kinds in sorted(kinds_set):
            if list(kinds) not in listed:
                listed.append(list(kinds))
                added += 1
    with open(compiled.SIGNATURES, "w", encoding="utf-8") as handle:
        json.dump({"about": "argument types each kernel is compiled for ahead of time "
                            "(tools/build_kernels.py --record)",
                   "kernels": {key: current[key] for key in sorted(current)}},
                  handle, indent=1)
        handle.write("\n")
    return added


def record() -> dict:
    """Run the workloads whose kernel calls the module is built for: the bundled models and
    test meshes through every stage and binding, a picture, and the shared meshes if present."""
    os.environ["FORCERIG_JIT"] = "1"
    compiled = _compiled()
    compiled.recording = {}
    import warnings

    import forcerig
    from forcerig.core.defaults import BINDINGS
    from forcerig.data import DEMO_MODEL

    root = os.path.join(HERE, "..")
    meshes = [DEMO_MODEL, *sorted(glob.glob(os.path.join(os.path.dirname(DEMO_MODEL), "*.obj")))]
    meshes += sorted(glob.glob(os.path.join(root, "tests", "data", "*.obj")))
    meshes += sorted(glob.glob(os.path.join(root, "tests", "data", "*.ply")))
    shared = os.path.join(root, "..", "shared", "data", "meshes")
    for name in ("homer.obj", "spot.obj", "horse.ply", "armadillo.obj", "octopus_low.obj",
                 "fertility.off", "cheburashka.obj"):
        if os.path.exists(os.path.join(shared, name)):
            meshes.append(os.path.join(shared, name))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for path in dict.fromkeys(meshes):
            for options in ({}, {"method": "paper"}, {"voxel_size": 1 / 32},
                            {"voxel_size": 1 / 128}, {"placement": "even"}):
                try:
                    result = forcerig.rig(path, allow_single_joint=True, **options)
                except forcerig.ForcerigError:
                    continue
            print(f"recorded {os.path.basename(path)}", flush=True)
        model, skeleton = result.model, result.skeleton
        for binding in BINDINGS:
            forcerig.bind(model, skeleton, method=binding)
        import io

        from forcerig.render import render_rig

        render_rig(io.BytesIO(), model.input_vertices, model.input_faces,
                   skeletons=[(skeleton, "tab:red", "forcerig")], views=("front",))
    return compiled.recording


def merge_folder(folder: str) -> dict:
    """The kinds written by runs with ``FORCERIG_RECORD_KERNELS=folder``."""
    recorded: dict = {}
    for path in glob.glob(os.path.join(folder, "kernels-*.json")):
        with open(path, encoding="utf-8") as handle:
            for key, listed in json.load(handle).items():
                if key.startswith("forcerig."):  # not the kernels a test file defines
                    recorded.setdefault(key, set()).update(tuple(kinds) for kinds in listed)
    return recorded


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output-dir")
    parser.add_argument("--record", action="store_true")
    parser.add_argument("--merge", metavar="DIR")
    args = parser.parse_args()
    if args.record or args.merge:
        recorded = record() if args.record else merge_folder(args.merge)
        added = merge(recorded, _compiled())
        print(f"{added} new kernel signatures in {_compiled().SIGNATURES}")
        return
    build(args.output_dir)


if __name__ == "__main__":
    main()
