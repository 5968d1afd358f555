"""The package's imports, measured from its source (the abstract syntax tree; nothing is run).

Two questions, for ``docs/ARCHITECTURE.md``'s rules:

* **Does every import point down?** Each folder of ``src/forcerig/`` stands on a floor
  (:data:`FLOORS`); a module may import its own folder and the floors below it, never one
  above. ``--check`` lists every import that points up (or sideways between two rooms of the
  same top floor that do not say so in :data:`FLOORS`) and exits 1 when there is one.
* **How many imports sit inside functions, and why?** Every ``import`` statement inside a
  function (or a method) is counted; each must say why it is there, in a comment on its line
  or on a comment line above the block of imports it opens: ``optional dependency`` (bpy, embreex, scikit-learn, dask, ...) or
  ``start-up time`` (the command line and ``import forcerig`` load the numerical modules only
  when a command needs them).

Usage::

    python tools/imports.py            # the figures
    python tools/imports.py --list     # every import inside a function, with its reason
    python tools/imports.py --check    # exit 1 on an upward import or an unexplained one
"""

from __future__ import annotations

import argparse
import ast
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
PACKAGE = os.path.normpath(os.path.join(HERE, "..", "src", "forcerig"))

#: The floors, from the ground up: a folder (or top-level module) may import its own and any
#: lower floor's. The rooms users enter share the top floors, in the order they use each other.
FLOORS = (
    ("core", "data"),
    ("geometry",),
    ("io",),
    ("voxels",),
    ("field",),
    ("skeleton",),
    ("body",),
    ("binding",),
    ("motion",),
    ("export",),
    ("pipeline",),
    ("render",),
    ("viewer", "evaluate"),
    ("batch",),
    ("cli",),
    ("__init__",),
)

#: The words that say why an import sits inside a function.
REASONS = ("optional dependency", "start-up time")

FLOOR_OF = {room: level for level, rooms in enumerate(FLOORS) for room in rooms}


def modules(package: str = PACKAGE):
    """``(dotted name, path)`` of every module of the package."""
    root = os.path.dirname(package)
    for folder, dirs, files in os.walk(package):
        dirs[:] = sorted(d for d in dirs if not d.startswith((".", "__")))
        for name in sorted(files):
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                parts = os.path.relpath(path, root)[:-3].split(os.sep)
                if parts[-1] == "__init__":
                    parts = parts[:-1]
                yield ".".join(parts), path


def room_of(module: str) -> str:
    """The folder (or top-level module) of ``forcerig.X.Y``: ``X``; ``__init__`` for the
    package itself."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _target(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    base = base[:len(base) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def imports(module: str, path: str):
    """Every import of one module: ``(line, target module, names, inside a function, the
    comment on its line or the one above)``."""
    with open(path, encoding="utf-8") as handle:
        text = handle.read()
    lines = text.splitlines()
    tree = ast.parse(text, path)
    is_package = os.path.basename(path) == "__init__.py"
    found = []

    def comment(line: int) -> str:
        # The import's own line, else the comment line above the block of imports it is in.
        said = []
        if "#" in lines[line - 1]:
            said.append(lines[line - 1].split("#", 1)[1].strip())
        number = line - 1
        while number > 0 and lines[number - 1].lstrip().startswith(("from ", "import ")):
            number -= 1
        if number > 0 and lines[number - 1].lstrip().startswith("#"):
            said.append(lines[number - 1].split("#", 1)[1].strip())
        return " ".join(said)

    def visit(node, inside: bool):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Import):
                # One statement, one row (``import a, b`` is one statement), for the count;
                # every module it names, for the floors.
                found.append((child.lineno, child.names[0].name, (), inside,
                              comment(child.lineno), [a.name for a in child.names]))
            elif isinstance(child, ast.ImportFrom):
                target = _target(child, module, is_package)
                names = tuple(a.name for a in child.names)
                if target == "forcerig" or target.startswith("forcerig."):
                    # "from . import x" names modules as often as attributes.
                    subs = [f"{target}.{n}" for n in names]
                    found.append((child.lineno, target, names, inside, comment(child.lineno),
                                  subs))
                    continue
                found.append((child.lineno, target, names, inside, comment(child.lineno)))
            visit(child, inside or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                      ast.Lambda)))

    visit(tree, False)
    return found


def _resolve(target: str, subs, known: set, is_from: bool) -> list:
    """The package modules an import statement loads."""
    hits = [s for s in (subs or ()) if s in known]
    if hits:
        return hits
    if is_from:
        return [target] if target.startswith("forcerig") else []
    return [s for s in (subs or ()) if s == "forcerig" or s.startswith("forcerig.")]


def measure(package: str = PACKAGE) -> dict:
    """``inside`` (every import inside a function, as ``(module, line, target, reason)``)
    and ``upward`` (every import pointing to a higher floor, as ``(module, line, target)``)."""
    table = list(modules(package))
    known = {name for name, _ in table}
    inside, upward = [], []
    for module, path in table:
        here = room_of(module)
        for row in imports(module, path):
            line, target, names, in_function, said = row[:5]
            subs = row[5] if len(row) > 5 else None
            if in_function:
                inside.append((module, line, target, said))
            for loaded in _resolve(target, subs, known, bool(names)):
                there = room_of(loaded) if loaded != "forcerig" else "__init__"
                if there == here or here not in FLOOR_OF or there not in FLOOR_OF:
                    continue
                if FLOOR_OF[there] >= FLOOR_OF[here]:
                    upward.append((module, line, loaded))
    return {"inside": inside, "upward": upward}


def unexplained(inside) -> list:
    """The imports inside functions whose comment names no reason of :data:`REASONS`."""
    return [row for row in inside if not any(r in row[3].lower() for r in REASONS)]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--list", action="store_true",
                        help="every import inside a function, with its reason")
    parser.add_argument("--check", action="store_true",
                        help="exit 1 on an upward import or an import inside a function that "
                             "gives no reason")
    args = parser.parse_args(argv)
    figures = measure()
    inside, upward = figures["inside"], figures["upward"]
    silent = unexplained(inside)
    if args.list:
        for module, line, target, said in inside:
            print(f"{module}:{line}  {target}  # {said or '(no reason given)'}")
    for module, line, target in upward:
        print(f"upward: {module}:{line} imports {target}")
    for module, line, target, _ in silent:
        print(f"no reason: {module}:{line} imports {target} inside a function")
    print(f"imports inside functions: {len(inside)} "
          f"({sum(1 for r in inside if 'optional dependency' in r[3].lower())} optional "
          f"dependency, {sum(1 for r in inside if 'start-up time' in r[3].lower())} start-up "
          f"time, {len(silent)} without a reason); upward imports: {len(upward)}")
    return 1 if args.check and (upward or silent) else 0


if __name__ == "__main__":
    sys.exit(main())
