"""Output files: checked before any work, written atomically, stale temporaries swept.

Every file cgrender writes (images, videos, meshes, point clouds, motion files, reports)
goes through :func:`atomic_target` or :func:`write_atomic`:

1. the bytes go to a hidden temporary file in the target's own folder,
   ``.<name>.cgr-<pid>-<host>-<random><suffix>.tmp``;
2. on success it gets the permissions a plain ``open()`` would give (0666 & ~umask) and
   is renamed onto the target with :func:`os.replace` (atomic on POSIX), so a reader
   never sees half a file; on any exception it is removed and the target is untouched.

A process killed with SIGKILL cannot remove its temporary file.  The rule that cleans
up after it: before writing into a folder, :func:`sweep_stale` removes the temporaries
*of our own naming* in that folder whose writer is gone -- made on this host (the
``<host>`` tag) by a process id that no longer exists.  A temporary of a live process,
of another host (a shared filesystem) or of another program is never touched.

:func:`check_output` validates an output path before any rendering starts: the suffix,
the file-name length (including the temporary name's extra characters, which are
shortened when the target name is long), that the parent is a writable folder or can be
created, and that the target is not a folder.  Its errors are :class:`CgrenderError`
(exit status 2) naming the path.
"""
from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import socket
import zlib
from pathlib import Path
from typing import Iterable, Iterator

from ..errors import CgrenderError

_UMASK = os.umask(0)
os.umask(_UMASK)

# crc32 of the host name: tells this host's temporaries from another's on a shared folder
_HOST = f"{zlib.crc32(socket.gethostname().encode()) & 0xFFFF:04x}"
_TMP_RE = re.compile(r"^\..*\.cgr-(\d+)-([0-9a-f]{4})-[0-9a-f]{6}(\.[^.]*)?\.tmp(\.mp4)?$")
# the characters the temporary name adds besides the (possibly shortened) target name
_TMP_EXTRA = len(".") + len(".cgr-") + 10 + len("-0000-000000") + len(".tmp")


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def shorten(text, limit: int = 80) -> str:
    """``text`` cut to about ``limit`` characters for an error message (``...`` marks the
    cut and gives the full length)."""
    s = str(text)
    if len(s) <= limit:
        return s
    return f"{s[:limit - 20]}... ({len(s)} characters)"


def temp_name(target: Path) -> str:
    """The hidden temporary file name for ``target`` (see the module docstring)."""
    suffix = target.suffix if len(target.suffix) <= 8 else ""
    keep = _name_max(target.parent) - _TMP_EXTRA - len(suffix) - len(".")
    stem = os.fsencode(target.name)[:max(keep, 1)].decode("utf-8", "ignore")
    return f".{stem}.cgr-{os.getpid()}-{_HOST}-{secrets.token_hex(3)}{suffix}.tmp"


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:       # exists, owned by someone else
        return True
    except (OverflowError, OSError):
        return False
    return True


def sweep_stale(folder) -> list[Path]:
    """Remove the temporaries of our own naming in ``folder`` left by a dead process on
    this host (see the module docstring); return the paths removed."""
    removed = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in names:
        m = _TMP_RE.match(name)
        if m is None or m.group(2) != _HOST or _alive(int(m.group(1))):
            continue
        p = Path(folder) / name
        with contextlib.suppress(OSError):
            p.unlink()
            removed.append(p)
    return removed


def check_output(path, suffixes: Iterable[str] | None = None, what: str = "output") -> Path:
    """Validate the output path ``path`` before any work; return it as an absolute Path.

    Checks: the suffix is one of ``suffixes`` (lower case, with the dot; None: any),
    the name is not longer than the filesystem allows, ``path`` is not a folder, and the
    nearest existing ancestor is a folder we may write into (missing folders are made
    when writing).  Raises CgrenderError naming ``path``.
    """
    raw = os.fspath(path)
    shown = shorten(raw)
    if raw == "" or raw.endswith(os.sep):
        raise CgrenderError(f"{what} {shown!r}: not a file name")
    p = Path(os.path.abspath(raw))
    with contextlib.suppress(OSError):
        if p.is_dir():
            raise CgrenderError(f"{what} {shown!r}: is a folder; give a file name")
    if suffixes is not None:
        sfx = tuple(suffixes)
        if p.suffix.lower() not in sfx:
            raise CgrenderError(f"{what} {shown!r}: unsupported format "
                                f"{p.suffix.lower() or '(no suffix)'!r}; supported: "
                                f"{', '.join(sfx)}")
    for part in p.parts:
        if len(os.fsencode(part)) > 255:
            raise CgrenderError(f"{what} {shown!r}: a name in the path is "
                                f"{len(os.fsencode(part))} bytes; at most 255")
    if len(os.fsencode(str(p))) >= 4096:
        raise CgrenderError(f"{what} {shown!r}: path longer than 4095 bytes")
    try:
        if p.is_dir():
            raise CgrenderError(f"{what} {shown!r}: is a folder; give a file name")
        parent = p.parent
        while not parent.exists():
            parent = parent.parent
        if not parent.is_dir():
            raise CgrenderError(f"{what} {shown!r}: {shorten(str(parent))!r} is a file, "
                                "not a folder")
        limit = _name_max(parent)
        if len(os.fsencode(p.name)) > limit:
            raise CgrenderError(f"{what} {shown!r}: file name is {len(os.fsencode(p.name))} "
                                f"bytes; at most {limit}")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise CgrenderError(f"{what} {shown!r}: cannot write into folder "
                                f"{shorten(str(parent))!r} (permission denied)")
        if parent == p.parent and _is_pseudo_fs(parent):
            raise CgrenderError(f"{what} {shown!r}: {parent} does not hold regular files")
    except OSError as err:
        raise CgrenderError(f"{what} {shown!r}: {err.strerror or err}") from None
    return p


def _is_pseudo_fs(folder: Path) -> bool:
    """/proc and /sys take no new files even where access() says writable (root)."""
    parts = folder.resolve().parts
    return len(parts) > 1 and parts[1] in ("proc", "sys")


def _os_error(path: Path, err: OSError) -> CgrenderError:
    why = err.strerror or str(err)
    if err.errno == errno.ENAMETOOLONG:
        why = "file name too long"
    return CgrenderError(f"cannot write {shorten(str(path))!r}: {why}")


@contextlib.contextmanager
def atomic_target(path) -> Iterator[str]:
    """Yield a temporary file name beside ``path``; rename it onto ``path`` on success.

    Missing parent folders are created; stale temporaries in the folder are swept first
    (:func:`sweep_stale`).  On any exception the temporary file is removed and ``path``
    is left as it was.  An OSError creating the file becomes a CgrenderError.
    """
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        sweep_stale(target.parent)
        tmp = str(target.parent / temp_name(target))
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        os.close(fd)
    except OSError as err:
        raise _os_error(target, err) from None
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_atomic(path, data: bytes) -> None:
    """Write ``data`` to ``path`` through :func:`atomic_target`."""
    with atomic_target(path) as tmp, open(tmp, "wb") as f:
        f.write(data)
