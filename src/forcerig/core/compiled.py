"""forcerig's compiled kernels: built ahead of time with the package, else compiled by numba.

Every hot loop is a plain Python function decorated with :func:`kernel` (numba's ``njit``
options). ``pip install`` compiles the kernels once, ahead of time, into the extension module
``forcerig.core._aot`` (numba's ``pycc``, with the machine's C compiler; see ``setup.py`` and
``tools/build_kernels.py``), for the argument types listed in ``data/kernels.json``
(recorded by ``tools/build_kernels.py --record``). A call then runs that machine code
straight away: no numba import, no compiling, no cache to load, and a first run is as fast
as the hundredth. The module is built for the platform's generic CPU (no instruction set
beyond the platform's baseline), so a wheel built on one machine runs on any of its platform.
A call whose argument types were not built ahead of time, a ``parallel=True`` kernel (pycc
does not build them; only the octree ray caster has them), a source tree edited since the
module was built (its stamp, a hash of every ``.py`` of the package and of ``kernels.json``,
differs; ``python tools/build_kernels.py`` rebuilds it), a machine where it was not built, or
``FORCERIG_JIT=1`` use numba's JIT as before: ``numba.njit(cache=True)``, compiled on first
call and cached on disk.

Kernels that call kernels work in both: numba sees a :class:`Kernel` as its dispatcher
(``_numba_type_``), and the ahead-of-time build compiles the callees into the module.
"""

from __future__ import annotations

import glob
import hashlib
import json
import os

import numpy as np

#: The forcerig package folder (this file is in its ``core/``).
PACKAGE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: The argument types each kernel is built ahead of time for (``tools/build_kernels.py``).
SIGNATURES = os.path.join(PACKAGE, "data", "kernels.json")

#: Every kernel by ``module:qualname``, in the order the modules were imported.
REGISTRY: dict[str, "Kernel"] = {}

#: Set to a dict by ``tools/build_kernels.py --record`` (or by ``FORCERIG_RECORD_KERNELS=DIR``,
#: which writes it to ``DIR/kernels-PID.json`` at exit): the argument kinds each kernel is
#: called with from Python, ``{key: set of kinds}``.
recording: dict | None = None


def _write_recording(folder: str) -> None:
    with open(os.path.join(folder, f"kernels-{os.getpid()}.json"), "w", encoding="utf-8") as f:
        json.dump({key: sorted(kinds) for key, kinds in (recording or {}).items()}, f)


if os.environ.get("FORCERIG_RECORD_KERNELS"):
    import atexit

    recording = {}
    atexit.register(_write_recording, os.environ["FORCERIG_RECORD_KERNELS"])

_hooks: list = []  # (namespace, factory): numba-only names a module binds when numba loads
_numba = None
_aot = None  # {key: {kinds: function}} once looked up; {} when there is no usable module


def kernel(function=None, **options):
    """Decorator: ``function`` becomes a :class:`Kernel` compiled with numba ``options``.

    ``cache=True`` is implied (numba's on-disk cache, used when the ahead-of-time module
    lacks a signature). Used bare (``@kernel``) or with options (``@kernel(nogil=True)``).
    """
    def wrap(fn):
        made = Kernel(fn, options)
        REGISTRY[made.key] = made
        return made

    return wrap(function) if function is not None else wrap


def on_jit(namespace: dict, factory) -> None:
    """Bind ``factory()``'s names (numba intrinsics, ``prange``) in ``namespace`` once numba
    is loaded: only compiling needs them, and a run on ahead-of-time kernels loads no numba."""
    _hooks.append((namespace, factory))
    if _numba is not None:
        namespace.update(factory())


def load_numba():
    """Import numba (a few tenths of a second) and bind every module's numba-only names."""
    global _numba
    if _numba is None:
        import numba  # start-up time: only when a kernel compiles

        _numba = numba
        for namespace, factory in _hooks:
            namespace.update(factory())
    return _numba


class Kernel:
    """A compiled function: the ahead-of-time build for argument types it has, else numba.

    Attributes
    ----------
    py_func : function
        The Python source of the kernel.
    key : str
        ``module:qualname``, its name in ``data/kernels.json`` and the ahead-of-time module.
    options : dict
        numba's ``njit`` options (``cache=True`` added).
    """

    def __init__(self, function, options: dict):
        self.py_func = function
        self.options = {"cache": True, **options}
        self.key = f"{function.__module__}:{function.__qualname__}"
        self.__name__ = function.__name__
        self.__qualname__ = function.__qualname__
        self.__module__ = function.__module__
        self.__doc__ = function.__doc__
        self.__wrapped__ = function
        self._built = None
        self._dispatcher = None

    def __repr__(self) -> str:
        return f"<forcerig kernel {self.key}>"

    def __call__(self, *args):
        built = self._built
        if built is None:
            built = self._built = ahead_of_time_table().get(self.key, {})
        if built or recording is not None:
            kinds = tuple(map(kind_of, args))
            function = built.get(kinds)
            if function is not None:
                return function(*args)
            if recording is not None and None not in kinds:
                recording.setdefault(self.key, set()).add(kinds)
        return self.dispatcher(*args)

    @property
    def dispatcher(self):
        """numba's dispatcher of this kernel (importing numba on first use)."""
        if self._dispatcher is None:
            self._dispatcher = load_numba().njit(**self.options)(self.py_func)
        return self._dispatcher

    # What numba reads when a kernel calls another: its type and (for inline="always") its
    # options and source.
    @property
    def _numba_type_(self):
        return self.dispatcher._numba_type_

    @property
    def targetoptions(self):
        return self.dispatcher.targetoptions

    @property
    def parallel(self) -> bool:
        return bool(self.options.get("parallel"))


def kind_of(value) -> str | None:
    """The argument type numba would infer for ``value``, as the short text that
    ``data/kernels.json`` uses (``float64[2,C]``, ``uint8[1,C,ro]``, ``int64``), or None for a
    type not built ahead of time."""
    if isinstance(value, np.ndarray):
        dtype = value.dtype
        flags = value.flags
        if not (dtype.isnative and flags.aligned) or dtype.fields is not None:
            return None
        layout = "C" if flags.c_contiguous else "F" if flags.f_contiguous else "A"
        return f"{dtype.name}[{value.ndim},{layout}{'' if flags.writeable else ',ro'}]"
    if isinstance(value, bool | np.bool_):
        return "bool"
    if isinstance(value, int):
        return "int64" if -(1 << 63) <= value < (1 << 63) else None
    if isinstance(value, float):
        return "float64"
    if isinstance(value, np.number):
        return value.dtype.name
    return None


def source_stamp() -> str:
    """A hash of the package's Python sources and kernel signatures: the ahead-of-time module
    is used only where it was built from these very files."""
    digest = hashlib.sha256()
    for path in _package_sources() + [SIGNATURES] * os.path.exists(SIGNATURES):
        digest.update(os.path.relpath(path, PACKAGE).replace(os.sep, "/").encode())
        with open(path, "rb") as handle:
            digest.update(handle.read())
    return digest.hexdigest()[:15]  # 60 bits: an int64 in the module


def _package_sources() -> list[str]:
    """The package's ``.py`` files that an install holds: those in folders with an
    ``__init__.py`` all the way up."""
    found = []
    for folder, subfolders, files in os.walk(PACKAGE):
        if not os.path.exists(os.path.join(folder, "__init__.py")):
            subfolders.clear()
            continue
        subfolders.sort()
        found += [os.path.join(folder, name) for name in sorted(files) if name.endswith(".py")]
    return found


def export_name(key: str, index: int) -> str:
    """The ahead-of-time module's name for signature ``index`` of kernel ``key``."""
    module, qualname = key.split(":")
    return "k_" + module.replace(".", "_") + "__" + qualname.replace(".", "_") + f"__{index}"


def read_signatures() -> dict[str, list[list[str]]]:
    """``data/kernels.json``: ``{key: [[kind, ...], ...]}``."""
    try:
        with open(SIGNATURES, encoding="utf-8") as handle:
            return json.load(handle)["kernels"]
    except FileNotFoundError:
        return {}


def ahead_of_time_table() -> dict:
    """``{key: {kinds: function}}`` of the ahead-of-time module, or ``{}`` without a usable
    one (not built, built from other sources, or ``FORCERIG_JIT=1``)."""
    global _aot
    if _aot is None:
        _aot = {}
        if os.environ.get("FORCERIG_JIT", "") in ("", "0"):
            try:
                from . import _aot as module  # optional dependency: built by setup.py, absent in a plain checkout
            except ImportError:
                module = None
            if module is not None and module.stamp() == int(source_stamp(), 16):
                # A kernel the build left to the JIT (parallel, or one that did not compile
                # there) has no export: its calls go to numba.
                exports = {key: {tuple(kinds): getattr(module, export_name(key, i), None)
                                 for i, kinds in enumerate(listed)}
                           for key, listed in read_signatures().items()}
                _aot = {key: {kinds: function for kinds, function in built.items()
                              if function is not None}
                        for key, built in exports.items()}
    return _aot


def ahead_of_time() -> bool:
    """True when the kernels run from the ahead-of-time module."""
    return bool(ahead_of_time_table())


def numba_modules() -> list[str]:
    """Source files of forcerig that hold kernels."""
    found = []
    for path in _package_sources():
        with open(path, encoding="utf-8") as handle:
            if any(line.lstrip().startswith("@kernel") for line in handle):
                found.append(path)
    return found


def cache_is_warm(skip: tuple[str, ...] = ()) -> bool:
    """True when no kernel this run calls will be compiled: the ahead-of-time module is in
    use, or every module with kernels has index files in numba's cache.

    Parameters
    ----------
    skip : tuple of str
        Module stems whose kernels this run will not call (``octree`` when Embree casts the
        rays, ``render`` when no picture is drawn): numba caches a kernel only once it runs.
    """
    if ahead_of_time():
        return True
    # numba writes beside the source unless NUMBA_CACHE_DIR is set; then only there.
    cache_dir = os.environ.get("NUMBA_CACHE_DIR")
    for path in numba_modules():
        stem = os.path.splitext(os.path.basename(path))[0]
        if stem in skip:
            continue
        place = cache_dir or os.path.join(os.path.dirname(path), "__pycache__")
        if not glob.glob(os.path.join(place, "**", f"{stem}.*.nbi"), recursive=True):
            return False
    return True
