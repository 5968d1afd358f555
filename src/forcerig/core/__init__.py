"""The core every floor stands on: errors, options, result types, defaults, timing,
memory checks, JSON conversion and the compiled (numba) kernels. Imports no stage."""
