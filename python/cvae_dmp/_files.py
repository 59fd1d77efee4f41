"""The one writer of output files and the one opener of input files.

Outputs: a reader sees the old file or the whole new one, never a part, and nothing but a
regular file (or a symbolic link to one) is ever replaced: a path that names a FIFO, a
device, a socket or a folder is refused before anything is written.

The content goes to a hidden temporary file in the target's folder, is flushed to disk,
given the mode a plain ``open`` would give (``0o666`` less the umask, or the mode of the
file it replaces) and renamed over the target. A symbolic link is written through: its
target is replaced and the link kept. The temporary file is removed on any failure the
process survives; one left by a killed process (``kill -9``) carries the host and process
id in its name and is removed by the next write to the same file once that process is gone.

Inputs are opened for what they are: a FIFO, a device or a folder is refused before a byte
is read (a FIFO would block the reader for ever), and zip archives (npz, model files) are
checked for repeated member names and damaged members (CRC-32) by :mod:`zipfile`.
"""

from __future__ import annotations

import collections
import os
import secrets
import socket
import stat
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from cvae_dmp.errors import ArgumentTypeError, FileError

__all__ = [
    "check_output",
    "open_input",
    "open_zip",
    "path_name",
    "probe_folder",
    "write_atomically",
    "write_text",
]

#: What a file type other than a regular file is called in the errors.
_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def path_name(path: object, argument: str = "path") -> str:
    """The file name of ``path``, checked to be a ``str`` or ``os.PathLike`` of ``str``.

    Parameters
    ----------
    path : object
    argument : str
        The argument named in the error.

    Returns
    -------
    str

    Raises
    ------
    ArgumentTypeError
        For ``None``, bytes, numbers and other types.
    """
    name = os.fspath(path) if isinstance(path, str | os.PathLike) else None
    if not isinstance(name, str) or not name:
        raise ArgumentTypeError(
            f"{argument}: expected a non-empty path (str or os.PathLike), got {path!r}"
        )
    return name


def _refuse_special(name: str, mode: int, verb: str) -> None:
    """Raises FileError if ``mode`` is not that of a regular file; ``verb`` says what was
    wanted (``"read"``, ``"replaced"``)."""
    for test, kind in _KINDS:
        if test(mode):
            raise FileError(f"{name}: is {kind}, not a regular file; it is not {verb}")
    if not stat.S_ISREG(mode):
        raise FileError(f"{name}: not a regular file; it is not {verb}")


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


def check_output(path: str | os.PathLike, probe: bool = False) -> Path:
    """Checks that ``path`` can be created or replaced by a regular file, before any work.

    Parameters
    ----------
    path : str or os.PathLike
        The file (or a symbolic link to one) to write.
    probe : bool
        Also create and remove a temporary file next to it, so that a folder that cannot be
        written in (read-only, ``/proc``, permissions, also for root) is found now.

    Returns
    -------
    Path
        The file that will be written (symbolic links resolved).

    Raises
    ------
    ArgumentTypeError
        If ``path`` is not a str or os.PathLike.
    FileError
        If ``path`` exists and is not a regular file (a FIFO, a device, a socket, a folder),
        or (``probe``) its folder cannot be written in; the message names ``path``.
    FileNotFoundError
        If the folder of ``path`` does not exist; the message names ``path``.
    """
    name = path_name(path)
    target = Path(os.path.realpath(name))
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        pass
    except OSError as error:
        raise FileError(f"{name}: cannot be written ({error.strerror or error})") from None
    else:
        _refuse_special(name, mode, "replaced")
    if not target.parent.is_dir():
        raise FileNotFoundError(f"{name}: no such folder {target.parent}")
    if probe:
        try:
            probe_folder(target.parent)
        except FileError as error:
            raise FileError(f"{name}: {error}") from None
    return target


def probe_folder(folder: str | os.PathLike) -> None:
    """Checks that files can be created in ``folder`` by creating and removing one.

    Parameters
    ----------
    folder : str or os.PathLike
        An existing folder.

    Raises
    ------
    FileError
        If no file can be created there (read-only, ``/proc``, permissions, also for
        root); the message names ``folder``.
    """
    temporary = _temporary(Path(folder) / ".cvae_dmp")
    try:
        with open(temporary, "xb"):
            pass
        temporary.unlink()
    except OSError as error:
        raise FileError(f"cannot write in {folder} ({error.strerror or error})") from None


def _temporary(target: Path) -> Path:
    """A new temporary name next to ``target`` (host, process id and a random part)."""
    return target.parent / f"{_prefix(target)}{os.getpid()}.{secrets.token_hex(4)}.tmp"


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
    ArgumentTypeError
        If ``path`` is not a str or os.PathLike.
    FileError
        If ``path`` exists and is not a regular file (checked before ``write`` runs): a
        FIFO, a device or a folder is never replaced.
    FileNotFoundError
        If the folder of ``path`` does not exist; the message names ``path``.
    OSError
        If the file cannot be written (permissions, disk full); the error names ``path``,
        never a temporary file.
    """
    name = path_name(path)
    target = check_output(name)
    try:
        mode = stat.S_IMODE(target.stat().st_mode)
    except FileNotFoundError:
        mode = 0o666 & ~_umask()
    temporary = _temporary(target)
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


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` by :func:`write_atomically`.

    Parameters
    ----------
    path : str or os.PathLike
    text : str
    """
    write_atomically(path, lambda stream: stream.write(text.encode()))


def open_input(path: str | os.PathLike, argument: str = "path") -> BinaryIO:
    """Opens a regular file for reading; a FIFO, a device or a folder is refused unread.

    The file is opened without blocking (a FIFO swapped in after the check cannot block
    either) and checked again on the open descriptor.

    Parameters
    ----------
    path : str or os.PathLike
    argument : str
        The argument named when ``path`` has the wrong type.

    Returns
    -------
    BinaryIO
        The open file (a context manager), positioned at its start.

    Raises
    ------
    ArgumentTypeError
        If ``path`` is not a str or os.PathLike.
    FileNotFoundError
        If there is no such file.
    FileError
        If ``path`` is not a regular file, or cannot be opened (permissions); the message
        names it.
    """
    name = path_name(path, argument)
    try:
        _refuse_special(name, os.stat(name).st_mode, "read")
        descriptor = os.open(name, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    except FileNotFoundError:
        raise FileNotFoundError(f"{name}: no such file") from None
    except (FileError, ArgumentTypeError):
        raise
    except OSError as error:
        raise FileError(f"{name}: cannot be read ({error.strerror or error})") from None
    try:
        _refuse_special(name, os.fstat(descriptor).st_mode, "read")
        os.set_blocking(descriptor, True)
    except BaseException:
        os.close(descriptor)
        raise
    return os.fdopen(descriptor, "rb")


def open_zip(stream: BinaryIO, name: str, verify: bool = False) -> zipfile.ZipFile:
    """The zip archive in ``stream``, with distinct member names (and intact members).

    Parameters
    ----------
    stream : BinaryIO
        Seekable, e.g. from :func:`open_input`.
    name : str
        The file named in the errors.
    verify : bool
        Also read every member and check its CRC-32 (:meth:`zipfile.ZipFile.testzip`);
        without it a member's CRC is checked when it is read to its end.

    Returns
    -------
    zipfile.ZipFile

    Raises
    ------
    zipfile.BadZipFile
        If ``stream`` is not a zip archive, two members share a name (a reader would see
        only one of them), or (``verify``) a member is damaged; the message says which.
    """
    archive = zipfile.ZipFile(stream)
    try:
        counts = collections.Counter(archive.namelist())
        repeated = sorted(member for member, count in counts.items() if count > 1)
        if repeated:
            raise zipfile.BadZipFile(f"{name}: the members {repeated} appear more than once")
        damaged = archive.testzip() if verify else None
        if damaged is not None:
            raise zipfile.BadZipFile(f"{name}: the member {damaged!r} is damaged (bad CRC-32)")
    except BaseException:
        archive.close()
        raise
    return archive
