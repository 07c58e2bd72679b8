"""The figure: in the format its suffix names, written as every output is (the umask's mode, a
device written in place), with readable panel titles, whole episode ticks and the teacher's line
in the legends."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from strips_apprentice.cli import main
from strips_apprentice.errors import ExperimentError
from strips_apprentice.experiments import ResultStore
from strips_apprentice.experiments.plot import draw_results, figure_format, panels, plot_results

pytest.importorskip("matplotlib")

MAGIC = {"png": b"\x89PNG\r\n\x1a\n", "svg": b"<?xml", "pdf": b"%PDF-"}


@pytest.fixture
def store(tiny_results: Path) -> ResultStore:
    with ResultStore(tiny_results, create=False) as opened:
        yield opened  # type: ignore[misc]


@pytest.mark.parametrize("form", sorted(MAGIC))
def test_the_suffix_chooses_the_format(store: ResultStore, tmp_path: Path, form: str) -> None:
    path = plot_results(store, tmp_path / f"figure.{form.upper() if form == 'pdf' else form}")
    assert path.read_bytes().startswith(MAGIC[form])
    if form != "png":  # no date inside: the same results draw the same bytes
        again = plot_results(store, tmp_path / f"again.{form}")
        assert again.read_bytes() == path.read_bytes()


def test_an_unknown_suffix_is_refused_before_any_work(store: ResultStore, tmp_path: Path) -> None:
    for name, message in (("figure.jpg", "the suffix '.jpg' is no figure format"),
                          ("figure", "no suffix is no figure format")):
        with pytest.raises(ExperimentError, match=rf"{name}: {message}: name it with one of "
                                                  r"\.png, \.svg, \.pdf"):
            plot_results(store, tmp_path / name)
    assert list(tmp_path.iterdir()) == []
    assert figure_format("-") == "png" and figure_format(os.devnull) == "png"


def test_plot_command_names_the_file_of_an_unknown_suffix(
        tiny_results: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plot", str(tiny_results), "-o", str(tmp_path / "f.jpeg")]) == 1
    assert "f.jpeg: the suffix '.jpeg' is no figure format" in capsys.readouterr().err


def test_the_figure_follows_the_umask(store: ResultStore, tmp_path: Path) -> None:
    old = os.umask(0o027)
    try:
        path = plot_results(store, tmp_path / "figure.png")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o640


@pytest.mark.skipif(os.geteuid() != 0, reason="making a device node needs root")
def test_a_device_as_the_figure_is_written_in_place(store: ResultStore, tmp_path: Path) -> None:
    node = tmp_path / "null"
    os.mknod(node, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    before = os.stat(node)
    plot_results(store, node)
    after = os.stat(node)
    assert (after.st_ino, after.st_mode, after.st_rdev) == (before.st_ino, before.st_mode,
                                                            before.st_rdev)


def test_titles_ticks_and_legends(store: ResultStore) -> None:
    assert [p.title for p in panels(store)] == ["blocksworld p3, 22 states"]
    figure = draw_results(store)
    axes = figure.axes
    assert axes[0].get_title() == "blocksworld p3, 22 states"
    ticks = axes[-1].get_xticks()
    assert len(ticks) >= 3 and all(float(t).is_integer() for t in ticks)  # 4 episodes
    top, cumulative = axes[0], axes[1]
    assert "V_T(s0)" in [t.get_text() for t in top.get_legend().get_texts()]
    assert [t.get_text() for t in cumulative.get_legend().get_texts()] == ["teacher: e V_T(s0)"]


def test_experiment_refuses_an_unknown_figure_suffix_before_running(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from .conftest import write_tiny

    path = write_tiny(tmp_path, trials=1)
    out = tmp_path / "out"
    assert main(["experiment", str(path), "--out", str(out), "--plot", "f.gif"]) == 1
    assert "f.gif: the suffix '.gif' is no figure format" in capsys.readouterr().err
    assert not out.exists()


def test_export_csv_and_the_figure_into_fifos(tiny_results: Path, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    import threading

    got: dict[str, bytes] = {}

    def read(path: Path) -> None:
        with open(path, "rb") as handle:
            got[path.name] = handle.read()

    for name in ("episodes", "figure"):
        os.mkfifo(tmp_path / name)
    readers = [threading.Thread(target=read, args=(tmp_path / n,), daemon=True)
               for n in ("episodes", "figure")]
    for reader in readers:
        reader.start()
    assert main(["plot", str(tiny_results), "--export-csv", str(tmp_path / "episodes"),
                 "-o", str(tmp_path / "figure")]) == 0  # no suffix: PNG into a FIFO
    for reader in readers:
        reader.join(timeout=60)
    assert got["episodes"].startswith(b"experiment,agent,problem,trial,episode,")
    assert got["figure"].startswith(MAGIC["png"])
    assert all(stat.S_ISFIFO(os.stat(tmp_path / n).st_mode) for n in ("episodes", "figure"))
    capsys.readouterr()
