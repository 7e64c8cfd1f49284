"""Output paths, checked before any work and written so that finished work is never lost.

Every command that writes (``mission --out``, ``evaluate --json``, ``figure`` and
``reproduce --out``) prepares its paths first: a folder that is an existing file, a
file path that is an existing folder, or a place that cannot be created is an
:class:`OutputPathError` (the CLI prints it, exit code 2) before a single mission is
flown. A write that still fails at the end (the disk filled, the folder was removed)
keeps the text in a temporary file and says where.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


class OutputPathError(ValueError):
    """An output path that cannot be used; the message names it and why."""


def prepare_dir(path: str | Path, option: str = "--out") -> Path:
    """Create folder ``path`` (and its parents) now; it must end up a writable folder."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputPathError(f"{option} {str(path)!r} is an existing file; give a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputPathError(f"{option} {str(path)!r}: cannot create it ({_reason(err)})") from err
    if not os.access(path, os.W_OK):
        raise OutputPathError(f"{option} {str(path)!r}: the folder is not writable")
    return path


def check_dir(path: str | Path, option: str = "--out") -> Path:
    """Check that folder ``path`` could be made and written, without making it.

    For a command that must leave nothing behind when a later check refuses its input.
    """
    path = Path(path)
    if path.exists():
        return prepare_dir(path, option)
    parent = next((p for p in path.parents if p.exists()), Path("."))
    if not parent.is_dir():
        raise OutputPathError(f"{option} {str(path)!r}: {str(parent)!r} is an existing file")
    if not os.access(parent, os.W_OK):
        raise OutputPathError(
            f"{option} {str(path)!r}: cannot create it ({parent} is not writable)"
        )
    return path


def prepare_file(path: str | Path, option: str = "--json", new: bool = False) -> Path:
    """Check that file ``path`` can be written later: not a folder, its folder created.

    ``new``: the file must not exist yet (it would be overwritten).
    """
    path = Path(path)
    if path.is_dir():
        raise OutputPathError(f"{option} {str(path)!r} is a folder; give a file name")
    if new and path.exists():
        raise OutputPathError(
            f"{option} {str(path)!r} is an existing file; it is not overwritten: choose "
            "another name or delete it"
        )
    prepare_dir(path.parent, option=f"{option} folder")
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputPathError(f"{option} {str(path)!r} exists and is not writable")
    return path


def write_text(path: str | Path, text: str, option: str = "--json") -> Path:
    """Write ``text`` to ``path`` atomically; on failure keep it in a temporary file.

    Raises:
        OutputPathError: the write failed; the message names the file that holds the text.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
        return path
    except OSError as err:
        tmp.unlink(missing_ok=True)
        fd, kept = tempfile.mkstemp(prefix="skytwin-", suffix=path.suffix or ".txt")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        raise OutputPathError(
            f"{option} {str(path)!r}: could not write it ({_reason(err)}); the result is kept "
            f"in {kept}"
        ) from err


def _reason(err: OSError) -> str:
    return err.strerror or type(err).__name__
