"""The ``experiment`` and ``plot`` commands: database, summary, CSV and figure; exit status 1
for bad input and 2 for bad usage."""

from __future__ import annotations

import csv
import struct
from pathlib import Path

import pytest

from strips_apprentice.cli import main
from strips_apprentice.experiments import EPISODE_COLUMNS, ResultStore

from .conftest import comparable, write_tiny


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def test_experiment_writes_the_database_the_summary_the_csv_and_the_figure(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], tiny_reference: list) -> None:
    path = write_tiny(tmp_path)
    out = tmp_path / "out"
    code = main(["experiment", str(path), "--out", str(out), "--workers", "2",
                 "--export-csv", str(tmp_path / "episodes.csv")])
    stdout, stderr = capsys.readouterr()
    assert code == 0, stderr
    assert "6 trials run, 0 already there" in stderr
    rows = [line.split() for line in stdout.splitlines() if line.startswith("tiny ")]
    assert [r[2] for r in rows[:2]] == ["mbp", "kwik-mbp"]
    assert rows[0][3] == "3" and rows[0][-1] == "0"  # 3 trials, no violation
    with ResultStore(out) as store:
        assert comparable(store.episodes()) == tiny_reference
        (experiment,) = store.experiments()
        assert experiment["text"] == path.read_text() and experiment["version"]
    with open(tmp_path / "episodes.csv", newline="") as handle:
        table = list(csv.DictReader(handle))
    assert list(table[0]) == list(EPISODE_COLUMNS) and len(table) == 24
    # one column, rows (a), (b) and one trace row per agent that got traces (both here)
    width, height = png_size(out / "tiny.png")
    assert height > 2 * width
    # again: nothing to run; plot redraws from the database alone
    assert main(["experiment", str(path), "--out", str(out), "--no-plot"]) == 0
    assert "0 trials run, 6 already there" in capsys.readouterr().err
    assert main(["plot", str(out), "-o", str(tmp_path / "again.png")]) == 0
    assert png_size(tmp_path / "again.png") == (width, height)


def test_bad_experiment_files_exit_1_with_the_location(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_tiny(tmp_path)
    path.write_text(path.read_text().replace("[agents.mbp]", "[agents.mbp]\ndelt = 0.1"))
    assert main(["experiment", str(path), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "tiny.toml:15:1: error: key 'agents.mbp.delt'" in err
    assert "did you mean 'delta'?" in err
    assert not (tmp_path / "out").exists()  # nothing is created for a bad file


@pytest.mark.parametrize(("argv", "message"), [
    (["experiment", "figure3"], "'figure3' is no file and no shipped study"),
    (["experiment", "figure2", "--workers", "2", "--dask-local", "2"], "--workers"),
])
def test_bad_usage_exits_2(argv: list[str], message: str,
                           capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_plot_of_a_folder_without_results_exits_1(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plot", str(tmp_path)]) == 1
    assert "no results database" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
