"""One exception type for every user-facing failure.

The CLI catches :class:`SdfjointError` and prints its message as a single line
(``sdfjoint: error: ...``) with a non-zero exit; anything else is a bug.
"""

from __future__ import annotations


class SdfjointError(Exception):
    """A problem with the user's input or settings, explained in one line."""


class InputError(SdfjointError):
    """The input file is not a usable skinned mesh (format, accessors, values)."""


class SettingsError(SdfjointError):
    """An impossible or contradictory setting (height, voxel, clearance, ...).

    ``param`` names the library's parameter the message starts with (e.g.
    ``"voxel"``), so that a front end can name its own option instead.
    """

    def __init__(self, message: str, *, param: str | None = None):
        super().__init__(message)
        self.param = param


class MissingDependencyError(SdfjointError):
    """An optional dependency needed for the requested feature is not installed."""
