"""Errors a user can cause, and what the CLI turns into one-line messages.

Every error raised for bad input or bad options is a :class:`ForcerigError`; the CLI prints
``forcerig: error: <message>`` and exits with status 2, with no traceback. Anything else that
escapes is a bug in forcerig and keeps its traceback.

``InputError``
    a mesh, skeleton or rig that cannot be used;
``OptionError``
    an option out of range (``option`` names it, so the CLI can show its flag);
``OutputError`` (an ``OptionError``)
    an output that cannot be written where asked, or that would overwrite an input;
``UnusableRigError``
    the pipeline ran but the skeleton has a single joint; carries the rig and a voxel size
    measured to work;
``MissingDependencyError``
    an optional package is not installed.

File names in messages go through :func:`quote_name`, so a message is always one line.
"""

from __future__ import annotations

import os
import unicodedata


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
        super().__init__(f"{quote_name(source)}: {message}" if source else message)


def quote_name(name) -> str:
    """A file name as it can stand in a one-line message.

    A plain name stays as it is (``fox.glb``); one holding a control character (a newline, a
    tab, an escape) or a character that does not print, or ending in spaces, is shown as a
    Python string literal (``'fox\\n.glb'``), so that the message stays one line and says exactly
    which file it means.
    """
    text = os.fspath(name) if isinstance(name, os.PathLike) else str(name)
    if text and text == text.strip() and all(
            ch == " " or not unicodedata.category(ch).startswith(("C", "Z")) for ch in text):
        return text
    return repr(text)


def one_line(text: str) -> str:
    """``text`` with every control character escaped, so it prints as exactly one line."""
    return "".join(ch if ch == " " or not unicodedata.category(ch).startswith(("C", "Z"))
                   else ascii(ch)[1:-1] for ch in str(text))


class InputError(ForcerigError):
    """The mesh (or skeleton, or rig) given cannot be used: unreadable, empty, degenerate."""


class OptionError(ForcerigError):
    """An option has a value that cannot work (out of range, unknown name, too much memory).

    Parameters
    ----------
    message : str
        The whole message.
    source : str, optional
        The file it is about.
    option : str, optional
        The option's Python name (``n_rays``), when the message is ``f"{option} {problem}"``:
        the command line then shows the flag the user typed (``--rays``) in its place.
    problem : str, optional
        The message without the option's name (``must be an integer in [6, 10000], got 0``).
    """

    def __init__(self, message: str, source: str | None = None, *, option: str | None = None,
                 problem: str | None = None):
        super().__init__(message, source)
        self.option = option
        self.problem = problem


class OutputError(OptionError):
    """An output cannot be written where asked: a missing folder, a folder in its place, a folder
    that cannot be written, the wrong suffix for its format, or one of the command's inputs."""


class UnusableRigError(ForcerigError):
    """The pipeline ran but its skeleton is not a rig: a single joint, no bone to pose.

    Attributes
    ----------
    rig : Rig
        The rig that was made (write it anyway with :func:`forcerig.export.write`).
    suggested_voxel_size : float or None
        The coarsest voxel size measured to give a usable skeleton, None if none in the budget.
    tried : tuple of (float, int)
        Every voxel size tried for the suggestion and the joints its skeleton has.
    """

    def __init__(self, message: str, source: str | None = None, *, rig=None,
                 suggested_voxel_size: float | None = None, tried: tuple = ()):
        super().__init__(message, source)
        self.rig = rig
        self.suggested_voxel_size = suggested_voxel_size
        self.tried = tuple(tried)


class MissingDependencyError(ForcerigError):
    """An optional dependency needed for the requested feature is not installed."""


class ExternalToolError(ForcerigError):
    """A program forcerig hands work to (Blender, for FBX) failed or timed out."""
