"""Build the forcerig Blender extension: ``dist/forcerig_blender-VERSION.zip``.

The zip is the whole install, for the platform that builds it: the add-on's code
(``blender/forcerig_blender/``), its ``blender_manifest.toml`` (``version`` from
``pyproject.toml``; ``platforms`` and ``wheels`` filled in here) and, in ``wheels/``, forcerig's
wheel and the wheels of every dependency, for Blender's Python, but none of a package Blender
already ships: its numpy is the one every other wheel must work with, so the dependencies are
resolved against those versions (``pip download --constraint``).

    python tools/build_blender_addon.py [--out dist] [--blender-python .venv-blender/bin/python]

What Blender ships is read from ``--blender-python`` (the ``bpy`` venv that ``make test``
installs, or a Blender's own ``python``) when given, else it is :data:`BLENDER_SHIPS`, read
from bpy 5.0.1. Wheels come from PyPI through pip (``pip wheel`` for forcerig itself, ``pip
download --only-binary=:all:`` for the rest); nothing else is fetched. The zip's entries are
sorted and dated 1980-01-01, so the same wheels give the same bytes.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
import zipfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ADDON = os.path.join(ROOT, "blender", "forcerig_blender")
EXTENSION_ID = "forcerig_blender"

#: What Blender's Python has besides the standard library (bpy 5.0.1 from PyPI: its venv's
#: ``pip list``; Blender 4.2-5.0 bundle the same numpy 1.26.4 on Python 3.11): never bundled,
#: and the versions the dependencies must accept.
BLENDER_SHIPS = {
    "certifi": "2026.10.19.post1",
    "charset-normalizer": "3.5.3",
    "cython": "3.3.2",
    "idna": "3.22",
    "numpy": "1.26.4",
    "requests": "2.34.2",
    "urllib3": "2.8.1",
    "zstandard": "0.26.0",
}
#: Blender's Python version (4.2 to 5.0).
BLENDER_PYTHON_VERSION = "3.11"

#: Packages of a Python environment that are its tooling, not what Blender ships to add-ons.
_TOOLING = {"pip", "setuptools", "wheel", "bpy"}

#: The date of every zip entry (the earliest a zip can hold): the same files, the same bytes.
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def canonical(name: str) -> str:
    """A distribution name as PEP 503 compares them (``Charset_Normalizer`` ->
    ``charset-normalizer``)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def project_version() -> str:
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as handle:
        return tomllib.load(handle)["project"]["version"]


def blender_ships(blender_python: str | None) -> tuple[dict[str, str], str]:
    """The packages (canonical name -> version) and the ``X.Y`` Python version of Blender's
    Python: asked of ``blender_python`` when given, else :data:`BLENDER_SHIPS`."""
    if not blender_python:
        return dict(BLENDER_SHIPS), BLENDER_PYTHON_VERSION
    script = ("import importlib.metadata as m, json, sys; print(json.dumps({'python': "
              "'%d.%d' % sys.version_info[:2], 'packages': {d.metadata['Name']: d.version "
              "for d in m.distributions()}}))")
    # -I: only Blender's own packages (not a PYTHONPATH's, such as this checkout's src/).
    done = subprocess.run([blender_python, "-I", "-c", script], capture_output=True,
                          text=True, check=True)
    found = json.loads(done.stdout)
    packages = {canonical(name): version for name, version in found["packages"].items()
                if canonical(name) not in _TOOLING | {"forcerig"}}
    return packages, found["python"]


def wheel_name(filename: str) -> str:
    """The canonical distribution name of a wheel file."""
    return canonical(os.path.basename(filename).split("-")[0])


def blender_platforms(wheels: list[str]) -> list[str]:
    """Blender's platform names (``linux-x64``, ``windows-x64``, ``macos-arm64``...) that every
    platform-specific wheel in ``wheels`` runs on; empty when all are pure Python."""
    systems = {"manylinux": "linux", "musllinux": "linux", "linux": "linux", "win": "windows",
               "macosx": "macos"}
    machines = {"x86_64": "x64", "amd64": "x64", "aarch64": "arm64", "arm64": "arm64"}
    common = None
    for wheel in wheels:
        tags = os.path.basename(wheel)[:-len(".whl")].split("-")[-1]
        if tags == "any":
            continue
        platforms = set()
        for tag in tags.split("."):
            system = next((b for a, b in systems.items() if tag.startswith(a)), None)
            machine = next((b for a, b in machines.items() if tag.endswith(a)), None)
            if tag.endswith("universal2"):
                platforms |= {"macos-x64", "macos-arm64"}
            elif system and machine:
                platforms.add(f"{system}-{machine}")
        common = platforms if common is None else common & platforms
    return sorted(common or ())


def pip(*arguments: str, quiet_failure: bool = False, env: dict | None = None) -> bool:
    """Run this Python's pip; True when it succeeded (a failure raises unless
    ``quiet_failure``)."""
    done = subprocess.run([sys.executable, "-m", "pip", *arguments], env=env,
                          capture_output=quiet_failure)
    if done.returncode and not quiet_failure:
        raise SystemExit(f"pip {arguments[0]} failed (exit {done.returncode})")
    return done.returncode == 0


def collect_wheels(folder: str, ships: dict[str, str], python_version: str,
                   cache: str | None = None) -> tuple[str, list[str]]:
    """forcerig's wheel (built from this checkout) and its dependencies' (from PyPI), for
    Blender's Python on this platform, less what Blender ships.

    ``cache`` is a folder of wheels kept between builds: the dependencies are resolved from it
    alone when it holds them all (no network), else downloaded into it from PyPI.

    Returns
    -------
    folder : str
        Where the wheels are.
    names : list of str
        Their file names, sorted.
    """
    wheels = os.path.join(folder, "wheels")
    os.makedirs(wheels)
    # SOURCE_DATE_EPOCH: the wheel's entries dated as the zip's, so the same sources give the
    # same wheel.
    env = dict(os.environ, SOURCE_DATE_EPOCH="315532800")
    pip("wheel", "--quiet", "--no-deps", "--wheel-dir", wheels, ROOT, env=env)
    (forcerig_wheel,) = [os.path.join(wheels, f) for f in os.listdir(wheels)
                         if f.endswith(".whl")]
    constraints = os.path.join(folder, "blender-ships.txt")
    with open(constraints, "w") as handle:
        handle.writelines(f"{name}=={version}\n" for name, version in sorted(ships.items()))
    abi = "cp" + python_version.replace(".", "")
    target = ("--only-binary=:all:", "--python-version", python_version, "--implementation",
              "cp", "--abi", abi, "--constraint", constraints)
    downloads = cache or os.path.join(folder, "downloads")
    os.makedirs(downloads, exist_ok=True)
    # Resolved from the kept wheels alone (no network) when they hold them all; else the
    # missing ones are downloaded into them and the resolution repeated.
    offline = ("download", "--quiet", "--no-index", "--find-links", downloads, *target,
               "--dest", wheels, forcerig_wheel)
    if not (cache is not None and pip(*offline, quiet_failure=True)):
        pip("download", "--quiet", *target, "--dest", downloads, forcerig_wheel)
        os.remove(os.path.join(downloads, os.path.basename(forcerig_wheel)))  # kept fresh
        pip(*offline)
    kept = []
    for name in sorted(os.listdir(wheels)):
        if name.endswith(".whl") and wheel_name(name) not in ships:
            kept.append(name)
        else:
            os.remove(os.path.join(wheels, name))
    return wheels, kept


def manifest_text(version: str, wheels: list[str]) -> str:
    """The source manifest with ``version`` set and ``platforms`` and ``wheels`` added."""
    with open(os.path.join(ADDON, "blender_manifest.toml")) as handle:
        text = handle.read()
    text, count = re.subn(r'(?m)^version = ".*"$', f'version = "{version}"', text)
    if count != 1:
        raise SystemExit("blender/forcerig_blender/blender_manifest.toml: no `version = ` line")
    platforms = blender_platforms(wheels)
    # Top-level keys go before the first table ([permissions]).
    extra = ""
    if platforms:
        extra += "platforms = [" + ", ".join(f'"{p}"' for p in platforms) + "]\n"
    extra += "wheels = [\n" + "".join(f'  "./wheels/{w}",\n' for w in wheels) + "]\n\n"
    head, table, rest = text.partition("\n[")
    text = head.rstrip("\n") + "\n\n" + extra + (table.lstrip("\n") + rest if table else "")
    tomllib.loads(text)  # a manifest Blender can read
    return text


def write_zip(path: str, manifest: str, wheel_folder: str, wheels: list[str]) -> None:
    """The extension zip: the add-on's Python files, the manifest and ``wheels/``, in sorted
    order with fixed dates (wheels stored as they are: they are zips already)."""
    entries = []
    for name in sorted(os.listdir(ADDON)):
        if name.endswith(".py"):
            with open(os.path.join(ADDON, name), "rb") as handle:
                entries.append((name, handle.read(), zipfile.ZIP_DEFLATED))
    entries.append(("blender_manifest.toml", manifest.encode(), zipfile.ZIP_DEFLATED))
    partial = path + ".partial"
    with zipfile.ZipFile(partial, "w") as archive:
        for name, data, compression in entries:
            info = zipfile.ZipInfo(name, _ZIP_DATE)
            info.external_attr = 0o644 << 16
            archive.writestr(info, data, compress_type=compression)
        for wheel in wheels:
            info = zipfile.ZipInfo(f"wheels/{wheel}", _ZIP_DATE)
            info.external_attr = 0o644 << 16
            with open(os.path.join(wheel_folder, wheel), "rb") as source, \
                    archive.open(info, "w") as target:
                shutil.copyfileobj(source, target, 1 << 20)
    os.replace(partial, path)


def build(out_dir: str, blender_python: str | None = None, cache: str | None = None) -> str:
    """Build the extension zip into ``out_dir``; return its path (``cache``: see
    :func:`collect_wheels`)."""
    version = project_version()
    ships, python_version = blender_ships(blender_python)
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, f"{EXTENSION_ID}-{version}.zip")
    with tempfile.TemporaryDirectory(prefix="forcerig-addon-") as folder:
        wheel_folder, wheels = collect_wheels(folder, ships, python_version, cache)
        write_zip(path, manifest_text(version, wheels), wheel_folder, wheels)
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=os.path.join(ROOT, "dist"),
                        help="folder of the zip (default: dist/)")
    parser.add_argument("--blender-python", default=None,
                        help="Blender's Python (a bpy venv's python, or Blender's own): "
                             "what it ships is left out and pinned; default: bpy 5.0.1's list")
    parser.add_argument("--wheel-cache", default=None,
                        help="folder keeping the downloaded wheels between builds: a build "
                             "that finds every wheel there needs no network")
    args = parser.parse_args(argv)
    path = build(args.out, args.blender_python, args.wheel_cache)
    print(f"wrote {os.path.relpath(path)} ({os.path.getsize(path) / 2**20:.1f} MiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
