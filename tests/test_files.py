"""Output paths (``strips_apprentice.files``): a regular file or a new path is replaced
atomically; a FIFO, a character device and ``-`` are written in place and stay what they are; a
folder, a socket and a read-only file are refused by name."""

from __future__ import annotations

import os
import socket
import stat
import threading
from pathlib import Path

import pytest

from strips_apprentice.cli import main
from strips_apprentice.errors import InputFileError
from strips_apprentice.files import output_file, write_atomically

root_only = pytest.mark.skipif(os.geteuid() != 0, reason="making a device node needs root")


def identity(path: Path) -> tuple[int, int, int, int]:
    """What replacing a path would change: its inode, type and mode, and the device it names."""
    status = os.stat(path)
    return status.st_ino, stat.S_IFMT(status.st_mode), stat.S_IMODE(status.st_mode), \
        status.st_rdev


class Reader(threading.Thread):
    """Reads a FIFO to its end in the background (opening it for writing waits for a reader)."""

    def __init__(self, path: Path) -> None:
        super().__init__(daemon=True)
        self.path, self.data = path, b""

    def run(self) -> None:
        with open(self.path, "rb") as handle:
            self.data = handle.read()


def test_a_fifo_is_written_in_place_and_stays_a_fifo(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    before = identity(fifo)
    reader = Reader(fifo)
    reader.start()
    write_atomically(fifo, "(define (problem x))\n")
    reader.join(timeout=30)
    assert reader.data == b"(define (problem x))\n"
    assert identity(fifo) == before and sorted(tmp_path.iterdir()) == [fifo]


def test_generate_into_a_fifo(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    reader = Reader(fifo)
    reader.start()
    assert main(["generate", "blocksworld", "--size", "3", "-o", str(fifo)]) == 0
    reader.join(timeout=30)
    assert reader.data.startswith(b"(define (problem blocksworld-3)")
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    capsys.readouterr()


@root_only
def test_a_device_node_is_written_in_place_not_replaced(tmp_path: Path) -> None:
    # a node of the null device (1, 3), made for the test: the system's /dev/null is not risked
    node = tmp_path / "null"
    os.mknod(node, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    before = identity(node)
    write_atomically(node, "gone\n")
    with output_file(node, binary=True) as handle:
        handle.write(b"\x89PNG")
    assert identity(node) == before and sorted(tmp_path.iterdir()) == [node]


def test_a_terminal_is_written_in_place(tmp_path: Path) -> None:
    controller, terminal = os.openpty()
    try:
        name = Path(os.ttyname(terminal))
        before = identity(name)
        write_atomically(name, "shown\n")
        assert b"shown" in os.read(controller, 100)
        assert identity(name) == before
    finally:
        os.close(controller)
        os.close(terminal)


def test_dash_is_standard_output(capsysbinary: pytest.CaptureFixture[bytes],
                                 tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    write_atomically("-", "text\n")
    with output_file("-", binary=True) as handle:
        handle.write(b"\x89PNG\r\n")
    assert capsysbinary.readouterr().out == b"text\n\x89PNG\r\n"
    assert list(tmp_path.iterdir()) == []  # no file named '-'
    assert main(["generate", "blocksworld", "--size", "2", "-o", "-"]) == 0
    assert capsysbinary.readouterr().out.startswith(b"(define (problem blocksworld-2)")
    assert list(tmp_path.iterdir()) == []


def test_what_is_not_a_file_to_write_is_refused_by_name(tmp_path: Path) -> None:
    (tmp_path / "out").mkdir()
    with pytest.raises(InputFileError, match=r"out: is a folder, not a file"):
        write_atomically(tmp_path / "out", "x")
    server = socket.socket(socket.AF_UNIX)
    try:
        server.bind(str(tmp_path / "sock"))
        with pytest.raises(InputFileError, match=r"sock: is neither a file, a FIFO nor a "
                                                 r"character device: not written"):
            write_atomically(tmp_path / "sock", "x")
        assert stat.S_ISSOCK(os.stat(tmp_path / "sock").st_mode)
    finally:
        server.close()
    read_only = tmp_path / "kept.pddl"
    read_only.write_text("mine\n")
    read_only.chmod(0o444)
    with pytest.raises(InputFileError, match=r"kept.pddl: is read-only \(mode 444\): not "
                                             r"replaced"):
        write_atomically(read_only, "x")
    assert read_only.read_text() == "mine\n"
    with pytest.raises(InputFileError, match=r"the folder .*nowhere does not exist"):
        write_atomically(tmp_path / "nowhere" / "f", "x")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into any folder")
def test_a_folder_that_cannot_be_written_is_refused(tmp_path: Path) -> None:
    folder = tmp_path / "closed"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        with pytest.raises(InputFileError, match=r"new.pddl: cannot write there"):
            write_atomically(folder / "new.pddl", "x")
    finally:
        folder.chmod(0o755)


def test_an_error_while_writing_leaves_the_file_as_it_was(tmp_path: Path) -> None:
    target = tmp_path / "f.txt"
    target.write_text("old\n")
    with pytest.raises(RuntimeError), output_file(target) as handle:
        handle.write("half")
        raise RuntimeError
    assert target.read_text() == "old\n" and sorted(tmp_path.iterdir()) == [target]
