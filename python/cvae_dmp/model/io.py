"""One-file model format: a torch archive of plain data, written atomically."""

from __future__ import annotations

import os
from typing import Any

import torch

from cvae_dmp._files import open_input, open_zip, path_name, write_atomically
from cvae_dmp.errors import FileError, ModelFileError

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "READABLE_VERSIONS",
    "ModelFileError",
    "load_model",
    "save_model",
]

FORMAT = "cvae_dmp.model"
#: The version written; version 1 files (one force normalisation for all tasks) are read too.
FORMAT_VERSION = 2
READABLE_VERSIONS = (1, 2)


def save_model(path: str | os.PathLike, content: dict[str, Any]) -> None:
    """Write ``content`` with the format tag and version, atomically.

    See :func:`cvae_dmp._files.write_atomically`: a reader never sees a partial file, the
    file gets the umask's mode, a symbolic link is written through, and no temporary file
    is left behind.

    Parameters
    ----------
    path : str or os.PathLike
    content : dict
        Tensors, numbers, strings, lists and dicts of them.

    Raises
    ------
    FileError
        If ``path`` exists and is not a regular file (a FIFO, a device, a folder).
    OSError
        If the file cannot be written; the message names ``path``.
    """
    archive = {"format": FORMAT, "version": FORMAT_VERSION, **content}
    write_atomically(path, lambda stream: torch.save(archive, stream))


def load_model(path: str | os.PathLike) -> dict[str, Any]:
    """Read a file written by :func:`save_model` and check its format and version.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    dict
        The content (with the ``format`` and ``version`` keys).

    Raises
    ------
    ArgumentTypeError
        If ``path`` is not a str or os.PathLike (``None``, say).
    ModelFileError
        Saying whether the file is missing, not a regular file (a FIFO or a device is
        refused unread), unreadable (truncated, a damaged member whose CRC-32 does not
        match, repeated members, not a torch archive), not a cvae_dmp model, or of an
        unsupported format version.
    """
    name = path_name(path)
    try:
        stream = open_input(name)
    except FileNotFoundError:
        raise ModelFileError(f"{name}: no such model file") from None
    except FileError as err:
        raise ModelFileError(str(err)) from None
    with stream:
        try:
            open_zip(stream, name, verify=True).close()
            stream.seek(0)
            content = torch.load(stream, map_location="cpu", weights_only=True)
        except Exception as err:  # zipfile and torch.load raise many types for a damaged file
            raise ModelFileError(
                f"{name}: not a readable cvae_dmp model file (truncated, damaged or another "
                f"format: {type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''})"
            ) from None
    if not isinstance(content, dict) or content.get("format") != FORMAT:
        raise ModelFileError(f"{name}: a torch file, but not a cvae_dmp model")
    if content.get("version") not in READABLE_VERSIONS:
        raise ModelFileError(
            f"{name}: model format version {content.get('version')!r}; this cvae_dmp reads "
            f"versions {list(READABLE_VERSIONS)}"
        )
    return content
