"""forcerig's build: the package (pyproject.toml) and its kernels compiled ahead of time.

The extension module ``forcerig.core._aot`` is not C source: ``tools/build_kernels.py`` compiles
forcerig's numba kernels into it with numba's ``pycc`` and the machine's C compiler, so that
the first run after installing compiles nothing. Where that fails the package still installs
and numba compiles the kernels on first use, as in a plain source checkout.
"""

import os
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

HERE = os.path.dirname(os.path.abspath(__file__))


class BuildKernels(build_ext):
    def build_extension(self, ext):
        if ext.name != "forcerig.core._aot":
            return super().build_extension(ext)
        output_dir = os.path.dirname(os.path.abspath(self.get_ext_fullpath(ext.name)))
        os.makedirs(output_dir, exist_ok=True)
        sys.path.insert(0, os.path.join(HERE, "tools"))
        try:
            import build_kernels

            build_kernels.build(output_dir)
        except Exception as error:  # noqa: BLE001 - any failure leaves the kernels to the JIT
            print(f"forcerig: kernels not compiled ahead of time ({error}); numba compiles "
                  "them on first use instead", file=sys.stderr)


setup(ext_modules=[Extension("forcerig.core._aot", sources=[], optional=True)],
      cmdclass={"build_ext": BuildKernels})
