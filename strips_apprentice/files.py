"""Writing the files the toolkit produces (generated problems, exported models and graphs, CSV
tables): atomically, as ordinary tools do.

The text goes to a temporary file in the target's real folder, which then replaces the target in
one step: nothing half-written is left behind, whatever stops the process. A symbolic link is
written through (its target is replaced, the link stays); a new file gets the mode the umask
gives (``0666 & ~umask``), an existing one keeps its own.

Also :func:`display_path`: a path as messages show it (a value for messages, never one to
open).
"""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

from strips_apprentice.errors import InputFileError


def display_path(path: str | Path) -> str:
    """The path as the user would recognise it: relative to the working directory when inside it."""
    p = Path(path)
    try:
        return str(p.resolve().relative_to(Path.cwd().resolve()))
    except (ValueError, OSError):
        return str(p)


def _umask() -> int:
    mask = os.umask(0o022)  # reading the umask means setting it: restore it at once
    os.umask(mask)
    return mask


def write_atomically(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; return the file written (links resolved)."""
    given = Path(path)
    target = Path(os.path.realpath(given))  # through every link, dangling or not
    shown = str(given)  # as the user gave it
    directory = target.parent
    if not directory.is_dir():
        raise InputFileError(f"{shown}: the folder {given.parent} does not exist")
    if target.is_dir():
        raise InputFileError(f"{shown}: is a folder, not a file")
    try:
        mode = stat.S_IMODE(target.stat().st_mode)
    except FileNotFoundError:
        mode = 0o666 & ~_umask()
    except OSError as error:
        raise InputFileError(f"{shown}: cannot write: {error.strerror}") from None
    try:
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{target.name}.", suffix=".tmp")
    except OSError as error:
        raise InputFileError(f"{shown}: cannot write there: {error.strerror}") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
            os.fchmod(handle.fileno(), mode)
        os.replace(tmp, target)
    except OSError as error:
        Path(tmp).unlink(missing_ok=True)
        raise InputFileError(f"{shown}: cannot write: {error.strerror}") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target
