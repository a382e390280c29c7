"""Write files so that a reader never sees half of one: write a temporary sibling, then rename."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def unwritable_reason(path: str | Path) -> str | None:
    """Why ``path`` (a file or folder to be written, maybe not there yet) cannot be written, or
    None: the nearest part of it that exists must be a folder this process may create files in
    (tried with a hidden probe file, created and removed at once, so read-only and immutable
    folders are found even as root), and no part of the way may be a file."""
    path = Path(path)
    target = path if path.is_dir() else path.parent
    existing = target
    while not existing.exists():
        if existing.parent == existing:
            break
        existing = existing.parent
    if existing.exists() and not existing.is_dir():
        return f"{existing} is a file, not a folder"
    try:
        handle, probe = tempfile.mkstemp(prefix=".mjbench-write-probe.", dir=existing)
    except OSError as error:
        return f"{error.strerror.lower() if error.strerror else error} ({existing})"
    os.close(handle)
    os.unlink(probe)
    return None


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (same folder temp file + ``os.replace``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual mode
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path
