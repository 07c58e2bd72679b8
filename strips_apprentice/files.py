"""Writing the files the toolkit produces (generated problems, exported models and graphs, CSV
tables, figures): atomically where the target is a file, in place where it is not, as ordinary
tools do.

A regular file (or a new path) is written through a temporary file in the target's real folder,
which then replaces the target in one step: nothing half-written is left behind, whatever stops
the process. A symbolic link is written through (its target is replaced, the link stays); a new
file gets the mode the umask gives (``0666 & ~umask``), an existing one keeps its own.

Anything else is never replaced: a FIFO or a character device (``/dev/null``, a terminal) is
opened and written in place, as a shell's ``>`` would, and ``-`` is standard output. A folder, a
block device or a socket, a read-only file and a folder that cannot be written are errors naming
the path as the user gave it.

Also :func:`display_path`: a path as messages show it (a value for messages, never one to
open).
"""

from __future__ import annotations

import os
import stat
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from strips_apprentice.errors import InputFileError

STDOUT = "-"
"""The output path that means standard output."""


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


def _written_in_place(mode: int) -> bool:
    """A FIFO or a character device: a stream to write into, never a file to replace."""
    return stat.S_ISFIFO(mode) or stat.S_ISCHR(mode)


def _open_mode(binary: bool) -> str:
    return "wb" if binary else "w"


@contextmanager
def output_file(path: str | Path, binary: bool = False) -> Iterator[IO[Any]]:
    """A handle to write ``path`` through (UTF-8 text, or bytes when ``binary``), for output
    written piece by piece; the target is replaced (or written in place, see the module) when
    the block ends without an error, and left as it was when it raises."""
    if str(path) == STDOUT:
        if binary:
            sys.stdout.flush()  # text already buffered goes first
            yield sys.stdout.buffer
            sys.stdout.buffer.flush()
        else:
            yield sys.stdout
            sys.stdout.flush()
        return
    given = Path(path)
    target = Path(os.path.realpath(given))  # through every link, dangling or not
    shown = str(given)  # as the user gave it
    try:
        status: os.stat_result | None = target.stat()
    except FileNotFoundError:
        status = None
    except OSError as error:
        raise InputFileError(f"{shown}: cannot write: {error.strerror}") from None
    if status is not None and stat.S_ISDIR(status.st_mode):
        raise InputFileError(f"{shown}: is a folder, not a file")
    if status is not None and _written_in_place(status.st_mode):
        try:
            handle = open(target, _open_mode(binary),  # noqa: SIM115 (closed below)
                          encoding=None if binary else "utf-8")
        except OSError as error:
            raise InputFileError(f"{shown}: cannot write: {error.strerror}") from None
        with handle:
            yield handle
        return
    if status is not None and not stat.S_ISREG(status.st_mode):
        raise InputFileError(f"{shown}: is neither a file, a FIFO nor a character device: "
                             "not written")
    directory = target.parent
    if not directory.is_dir():
        raise InputFileError(f"{shown}: the folder {given.parent} does not exist")
    if status is not None and not (os.access(target, os.W_OK) and status.st_mode & 0o222):
        # a file made read-only is not replaced behind its owner's back, even by root
        raise InputFileError(f"{shown}: is read-only (mode {stat.S_IMODE(status.st_mode):o}): "
                             "not replaced; make it writable or write elsewhere")
    mode = 0o666 & ~_umask() if status is None else stat.S_IMODE(status.st_mode)
    import tempfile  # where a file is written: it imports shutil, random, bz2, lzma (5 ms)

    try:
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{target.name}.", suffix=".tmp")
    except OSError as error:
        raise InputFileError(f"{shown}: cannot write there: {error.strerror}") from None
    try:
        with os.fdopen(fd, _open_mode(binary), encoding=None if binary else "utf-8") as handle:
            yield handle
            handle.flush()
            os.fchmod(handle.fileno(), mode)
        os.replace(tmp, target)
    except OSError as error:
        Path(tmp).unlink(missing_ok=True)
        raise InputFileError(f"{shown}: cannot write: {error.strerror}") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_atomically(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path``, atomically where it is a file (see the module);
    return the path written (links resolved; ``-`` for standard output)."""
    with output_file(path) as handle:
        handle.write(text)
    return Path(path) if str(path) == STDOUT else Path(os.path.realpath(path))
