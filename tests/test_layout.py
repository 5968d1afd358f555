"""The package's layout holds its rules (``docs/ARCHITECTURE.md``): every import points down
the floors, and an import inside a function says why it is there (an optional dependency or
start-up time); measured from the source by ``tools/imports.py``."""

from __future__ import annotations

import importlib.util
import pathlib
import textwrap

import pytest

ROOT = pathlib.Path(__file__).parent.parent

spec = importlib.util.spec_from_file_location("imports_tool", ROOT / "tools" / "imports.py")
imports_tool = importlib.util.module_from_spec(spec)
spec.loader.exec_module(imports_tool)


def test_every_import_points_down():
    assert imports_tool.measure()["upward"] == []


def test_every_import_inside_a_function_says_why():
    inside = imports_tool.measure()["inside"]
    assert imports_tool.unexplained(inside) == []
    assert len(inside) <= 60


def test_every_folder_stands_on_a_floor():
    package = ROOT / "src" / "forcerig"
    rooms = {p.stem if p.is_file() else p.name for p in package.iterdir()
             if (p.is_dir() and (p / "__init__.py").exists()) or p.suffix == ".py"}
    assert rooms - {"__init__"} <= set(imports_tool.FLOOR_OF)


def _package(tmp_path, files: dict) -> pathlib.Path:
    root = tmp_path / "src" / "forcerig"
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))
    return root


def test_an_upward_import_and_a_silent_one_are_found(tmp_path):
    root = _package(tmp_path, {
        "__init__.py": "",
        "core/__init__.py": "",
        "core/options.py": "from ..pipeline import rig\n",
        "pipeline.py": ("def rig():\n"
                        "    import json\n"
                        "    # optional dependency: scikit-learn\n"
                        "    import sklearn\n"
                        "    from .core import options  # start-up time\n"),
    })
    found = imports_tool.measure(str(root))
    assert [(m, target) for m, _, target in found["upward"]] == [
        ("forcerig.core.options", "forcerig.pipeline")]
    assert [row[2] for row in found["inside"]] == ["json", "sklearn", "forcerig.core"]
    assert [row[2] for row in imports_tool.unexplained(found["inside"])] == ["json"]


@pytest.mark.parametrize("statement, loaded", [("from . import io, core", 2),
                                               ("import forcerig.core, forcerig.io", 2)])
def test_one_statement_is_counted_once(tmp_path, statement, loaded):
    root = _package(tmp_path, {"__init__.py": "", "core/__init__.py": "", "io/__init__.py": "",
                               "cli.py": f"def main():\n    {statement}  # start-up time\n"})
    found = imports_tool.measure(str(root))
    assert len(found["inside"]) == 1 and found["upward"] == []


def test_the_package_holds_at_most_18_entries_besides_its_init():
    """Each a folder per stage or service, the pipeline, or a room users enter
    (``docs/ARCHITECTURE.md``): a new module finds its folder rather than lying flat."""
    package = ROOT / "src" / "forcerig"
    entries = {p.name for p in package.iterdir()} - {"__init__.py", "__pycache__"}
    assert len(entries) <= 18, sorted(entries)
