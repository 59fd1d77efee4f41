"""One-file model format: a torch archive of plain data, written atomically."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import torch

__all__ = ["FORMAT", "FORMAT_VERSION", "ModelFileError", "load_model", "save_model"]

FORMAT = "cvae_dmp.model"
FORMAT_VERSION = 1


class ModelFileError(ValueError):
    """A model file that cannot be read: missing, truncated, not a model or another version."""


def save_model(path: str | os.PathLike, content: dict[str, Any]) -> None:
    """Write ``content`` with the format tag and version, atomically.

    The archive goes to a temporary file in the same folder, is flushed to disk, and then
    replaces ``path``, so a reader never sees a partial file.

    Parameters
    ----------
    path : str or os.PathLike
    content : dict
        Tensors, numbers, strings, lists and dicts of them.
    """
    target = Path(path)
    handle, temporary = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent or ".")
    try:
        with os.fdopen(handle, "wb") as stream:
            torch.save({"format": FORMAT, "version": FORMAT_VERSION, **content}, stream)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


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
    ModelFileError
        Saying whether the file is missing, unreadable (truncated or not a torch archive),
        not a cvae_dmp model, or of an unsupported format version.
    """
    name = os.fspath(path)
    if not Path(name).is_file():
        raise ModelFileError(f"{name}: no such model file")
    try:
        content = torch.load(name, map_location="cpu", weights_only=True)
    except Exception as err:  # torch.load raises many types for a damaged file
        raise ModelFileError(
            f"{name}: not a readable cvae_dmp model file (truncated or another format: "
            f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''})"
        ) from None
    if not isinstance(content, dict) or content.get("format") != FORMAT:
        raise ModelFileError(f"{name}: a torch file, but not a cvae_dmp model")
    if content.get("version") != FORMAT_VERSION:
        raise ModelFileError(
            f"{name}: model format version {content.get('version')!r}; this cvae_dmp reads "
            f"version {FORMAT_VERSION}"
        )
    return content
