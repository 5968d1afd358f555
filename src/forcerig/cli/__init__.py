"""The ``forcerig`` command line: parses options, calls the library, prints. Nothing else.

Errors caused by the user's input (a :class:`~forcerig.core.errors.ForcerigError`) are printed as one
line, ``forcerig: error: ...``, and the process exits with status 2.

:mod:`.parser` builds the parser and names options by their flags, :mod:`.checks` checks what
the user gave before the work, :mod:`.commands` runs each command, and :mod:`.terminal` holds
the progress, messages and exit codes.
"""

from __future__ import annotations

import signal
import sys
import warnings

from .commands import COMMANDS
from .parser import FLAGS, build_parser, error_text
from .terminal import (EXIT_TERMINATED, EXIT_USAGE, Terminated, TerminalProgress,
                       flush_warnings, on_sigterm)

__all__ = ["main", "build_parser", "error_text", "COMMANDS", "FLAGS", "TerminalProgress",
           "EXIT_USAGE", "EXIT_TERMINATED"]


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from ..core.errors import ForcerigError

    previous = None
    try:
        previous = signal.signal(signal.SIGTERM, on_sigterm)
    except ValueError:  # not the main thread: leave signals alone
        pass
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                status = COMMANDS[args.command](args)
            except ForcerigError as exc:
                flush_warnings(caught)
                print(f"forcerig: error: {error_text(exc)}", file=sys.stderr)
                return EXIT_USAGE
            except KeyboardInterrupt:
                print("forcerig: interrupted", file=sys.stderr)
                return 130
            except Terminated:
                print("forcerig: terminated", file=sys.stderr)
                return EXIT_TERMINATED
            flush_warnings(caught)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    return status or 0
