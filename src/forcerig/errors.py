"""Errors a user can cause, and what the CLI turns into one-line messages.

Every error raised for bad input or bad options is a :class:`ForcerigError`; the CLI prints
``forcerig: error: <message>`` and exits with status 2, with no traceback. Anything else that
escapes is a bug in forcerig and keeps its traceback.
"""

from __future__ import annotations


class ForcerigError(Exception):
    """Base class of every error caused by the user's input or options.

    Parameters
    ----------
    message : str
        What is wrong, in one line, quoting what was received.
    source : str, optional
        The file (or object) the problem is about; prefixed to the message.
    """

    def __init__(self, message: str, source: str | None = None):
        self.source = source
        self.message = message
        super().__init__(f"{source}: {message}" if source else message)


class InputError(ForcerigError):
    """The mesh (or skeleton, or rig) given cannot be used: unreadable, empty, degenerate."""


class OptionError(ForcerigError):
    """An option has a value that cannot work (out of range, unknown name, too much memory)."""


class MissingDependencyError(ForcerigError):
    """An optional dependency needed for the requested feature is not installed."""


class ExternalToolError(ForcerigError):
    """A program forcerig hands work to (Blender, for FBX) failed or timed out."""
