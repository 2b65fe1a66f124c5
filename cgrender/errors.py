"""User-facing errors and exit codes.

Exit codes: 0 success, 1 internal error (a bug in cgrender), 2 user error (bad scene,
bad option, unreadable file).  Every error a user can cause is a :class:`CgrenderError`
(or a subclass); anything else reaching the CLI is an internal error.
"""
from __future__ import annotations

from dataclasses import dataclass

EXIT_OK = 0
EXIT_FAILURE = 1      # internal error, or a comparison outside tolerance
EXIT_USER_ERROR = 2


@dataclass(frozen=True)
class Location:
    """A position in a source file: 1-based line and column, as editors show them."""

    file: str
    line: int
    col: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


class CgrenderError(Exception):
    """An error the user caused; the CLI prints ``str(err)`` and exits with status 2.

    ``str(err)`` reads ``file:line:col: key.path: message`` with the parts that are known.
    """

    exit_code = EXIT_USER_ERROR

    def __init__(self, message: str, *, location: Location | None = None, key: str | None = None):
        self.message = message
        self.location = location
        self.key = key
        super().__init__(str(self))

    def __str__(self) -> str:
        parts = []
        if self.location is not None:
            parts.append(str(self.location))
        if self.key:
            parts.append(self.key)
        parts.append(self.message)
        return ": ".join(parts)


class SceneError(CgrenderError):
    """The scene file is malformed or refers to something that does not exist."""


class MeshError(CgrenderError):
    """A mesh file is missing, unreadable or holds no usable triangles."""


class ImageError(CgrenderError):
    """An image file is missing, unreadable, or of an unsupported format."""


class MocapError(CgrenderError):
    """A motion-capture (BVH) file is missing, unreadable or malformed; the message names
    the file and the 1-based line."""
