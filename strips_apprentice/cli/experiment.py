"""``experiment`` and ``plot``: run experiment files into SQLite; draw their figure."""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
from pathlib import Path
from typing import Any

from strips_apprentice.cli.options import COMMAND_HELP, UsageError, count, positive
from strips_apprentice.files import write_atomically

# strips_apprentice.experiments is imported in the commands, not here: it brings sqlite3,
# tomllib and concurrent.futures, which the other commands' start-up does without


def add_experiment(commands: Any) -> None:
    experiment = commands.add_parser(
        "experiment", help=COMMAND_HELP["experiment"],
        description="Run every trial of the experiment FILEs not yet in DIR/results.sqlite "
                    "(a run stopped at any moment resumes), then plot them. FILE may be the "
                    "name of a shipped study, such as figure2.")
    experiment.add_argument("files", metavar="FILE", nargs="+",
                            help="experiment file (TOML), or the name of a shipped study")
    experiment.add_argument("--out", type=Path, metavar="DIR",
                            help="results folder (default: results/NAME, NAME the study or "
                                 "the first file's name)")
    experiment.add_argument("--trials", type=positive(int),
                            help="trials per agent and problem (default: each file's)")
    experiment.add_argument("--workers", type=positive(int),
                            help="processes of the local pool (default: every core)")
    dask = experiment.add_mutually_exclusive_group()
    dask.add_argument("--dask-scheduler", metavar="ADDRESS",
                      help="run the trials on a running Dask distributed cluster")
    dask.add_argument("--dask-local", type=positive(int), metavar="N",
                      help="start a local Dask cluster of N workers and run on it")
    experiment.add_argument("--export-csv", type=Path, metavar="FILE",
                            help="also write every stored episode as one flat CSV table")
    experiment.add_argument("--no-plot", action="store_true", help="do not draw the figure")
    experiment.add_argument("--plot", type=Path, metavar="FILE",
                            help="figure file (default: DIR/NAME.png)")


def add_plot(commands: Any) -> None:
    plot = commands.add_parser("plot", help=COMMAND_HELP["plot"],
                               description="Draw the Figure 2 plot matrix of the results in "
                                           "DIR/results.sqlite.")
    plot.add_argument("out", type=Path, metavar="DIR",
                      help="results folder of an experiment (holding results.sqlite)")
    plot.add_argument("-o", "--output", type=Path, metavar="FILE",
                      help="figure file (default: DIR/NAME.png, NAME the stored study)")
    plot.add_argument("--study", help="plot only the experiments of this study")
    plot.add_argument("--export-csv", type=Path, metavar="FILE",
                      help="also write every stored episode as one flat CSV table")


def _experiment_files(names: list[str]) -> tuple[list[Path], str]:
    from strips_apprentice.experiments import shipped_studies, study_files

    """Files, with shipped study names expanded; and the name of the run."""
    files: list[Path] = []
    label = ""
    for name in names:
        path = Path(name)
        if path.exists() or path.suffix == ".toml" or os.sep in name:
            files.append(path)
            label = label or path.stem
            continue
        found = study_files(name)
        if not found:
            studies = shipped_studies()
            raise UsageError(f"'{name}' is no file and no shipped study (shipped: "
                             f"{', '.join(studies) or 'none'})")
        files.extend(found)
        label = label or name
    return files, label


def cmd_experiment(args: argparse.Namespace) -> int:
    from strips_apprentice.experiments import (
        ResultStore,
        dask_executor,
        format_summary,
        load_experiment,
        process_pool,
        run_experiments,
        summarize,
    )

    if args.workers is not None and (args.dask_local or args.dask_scheduler):
        raise UsageError("--workers sets the local process pool: not with Dask "
                         "(--dask-local N sets its workers)")
    files, label = _experiment_files(args.files)
    if args.plot is not None and not args.no_plot:  # an unknown suffix before the trials
        from strips_apprentice.experiments.plot import figure_format
        figure_format(args.plot)
    experiments = [load_experiment(f) for f in files]
    if args.trials is not None:
        experiments = [e.with_trials(args.trials) for e in experiments]
    studies = {e.study for e in experiments}
    study = next(iter(studies)) if len(studies) == 1 else None
    label = study or label
    out = args.out or Path("results") / label
    if args.dask_scheduler or args.dask_local:
        executor = dask_executor(args.dask_scheduler, args.dask_local)
        where = (f"the Dask cluster at {args.dask_scheduler}" if args.dask_scheduler
                 else f"a local Dask cluster of {count(args.dask_local, 'worker')}")
    else:
        executor = process_pool(args.workers)
        workers = args.workers or os.cpu_count() or 1
        where = f"a pool of {count(workers, 'process', 'processes')}"
    with ResultStore(out) as store:
        pending = sum(e.trials * len(e.agents) * len(e.problems) for e in experiments)
        print(f"{count(len(experiments), 'experiment')}, {count(pending, 'trial')}, on "
              f"{where}; results in "
              f"{store.path}", file=sys.stderr)
        try:
            with executor as pool:
                summary = run_experiments(experiments, store, pool)
        except KeyboardInterrupt:
            done = sum(len(store.finished(e.name)) for e in experiments)
            print(f"interrupted: {done} of {count(pending, 'trial')} "
                  f"{'is' if done == 1 else 'are'} in {store.path}; run the same "
                  "command again to resume", file=sys.stderr)
            raise
        print(f"{count(summary.ran, 'trial')} run, {summary.skipped} already there, in "
              f"{summary.seconds:.1f} s", file=sys.stderr)
        print(format_summary(summarize(store)))
        figure = None if args.no_plot else args.plot or out / f"{label}.png"
        if figure is not None and importlib.util.find_spec("matplotlib") is None:
            print("warning: no figure, matplotlib is not installed (pip install "
                  "'strips_apprentice[plot]'; then: plot DIR)", file=sys.stderr)
            figure = None
        _export_and_plot(store, args.export_csv, figure, None)
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from strips_apprentice.experiments import ResultStore

    with ResultStore(args.out, create=False) as store:
        studies = {e["study"] for e in store.experiments()}
        name = args.study or (next(iter(studies)) if len(studies) == 1 else None) or "results"
        _export_and_plot(store, args.export_csv, args.output or args.out / f"{name}.png",
                         args.study)
    return 0


def _export_and_plot(store: Any, csv_path: Path | None, figure: Path | None,
                     study: str | None) -> None:
    import csv
    import io

    from strips_apprentice.experiments import EPISODE_COLUMNS
    from strips_apprentice.experiments.plot import plot_results  # imports matplotlib

    if csv_path is not None:
        text = io.StringIO()
        writer = csv.DictWriter(text, EPISODE_COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(store.episodes())
        write_atomically(csv_path, text.getvalue())
        print(f"wrote {csv_path}", file=sys.stderr)
    if figure is not None:
        print(f"wrote {plot_results(store, figure, study)}", file=sys.stderr)
