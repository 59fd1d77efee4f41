"""Atomic file writes: a reader sees the old file or the whole new one, never a part.

The content goes to a hidden temporary file in the target's folder, is flushed to disk,
given the mode a plain ``open`` would give (``0o666`` less the umask, or the mode of the
file it replaces) and renamed over the target. A symbolic link is written through: its
target is replaced and the link kept. The temporary file is removed on any failure the
process survives; one left by a killed process (``kill -9``) carries the host and process
id in its name and is removed by the next write to the same file once that process is gone.
"""

from __future__ import annotations

import os
import secrets
import socket
import stat
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

__all__ = ["write_atomically"]


def _umask() -> int:
    """The process's umask (read by setting and restoring it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _prefix(target: Path) -> str:
    """The start of the temporary names of ``target``: ``.<name>.<host>.``."""
    return f".{target.name}.{socket.gethostname()}."


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def _remove_stale(target: Path) -> None:
    """Removes the temporary files of ``target`` left by processes of this host that died."""
    prefix = _prefix(target)
    for leftover in target.parent.glob(f"{prefix}*.tmp"):
        pid = leftover.name[len(prefix) :].split(".")[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            leftover.unlink(missing_ok=True)


def write_atomically(path: str | os.PathLike, write: Callable[[BinaryIO], None]) -> None:
    """Write a file by ``write(stream)`` atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The file (or a symbolic link to it) to create or replace.
    write : callable
        Writes the content to the binary stream it is given.

    Raises
    ------
    FileNotFoundError
        If the folder of ``path`` does not exist; the message names ``path``.
    OSError
        If the file cannot be written (permissions, disk full); the error names ``path``,
        never a temporary file.
    """
    name = os.fspath(path)
    target = Path(os.path.realpath(name))
    if not target.parent.is_dir():
        raise FileNotFoundError(f"{name}: no such folder {target.parent}")
    try:
        mode = stat.S_IMODE(target.stat().st_mode)
    except FileNotFoundError:
        mode = 0o666 & ~_umask()
    temporary = target.parent / f"{_prefix(target)}{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        _remove_stale(target)
        with open(temporary, "xb") as stream:
            write(stream)
            stream.flush()
            os.fchmod(stream.fileno(), mode)
            os.fsync(stream.fileno())
        os.replace(temporary, target)
    except BaseException as error:
        temporary.unlink(missing_ok=True)
        if isinstance(error, OSError) and error.errno is not None:
            raise OSError(error.errno, error.strerror, name) from None
        raise
