"""The core every floor stands on: errors, options, result types, defaults, timing, JSON
conversion and the compiled (numba) kernels. Imports no stage."""

#: The package's version (``pyproject.toml`` says the same), here at the bottom so that every
#: floor that writes it into a file can import it.
__version__ = "0.1.0"
