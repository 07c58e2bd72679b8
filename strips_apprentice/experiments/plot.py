"""The plot matrix of Figure 2 (section 4.2), from any results database.

A column per panel (an experiment and one of its problems, in the order they were run); rows:
(a) U_A(s0) per episode, (b) the average undiscounted cumulative reward (the sum of the returns
of episodes 1..e), then one row per agent that ever received a trace: the proportion of trials
in which it got one, per episode. Curves are means over the trials, with bands of a 95%
confidence interval of the mean (1.96 standard errors, normal approximation). The teacher's
V_T(s0), and its expected cumulative reward e * V_T(s0), are dashed. KWIK is red, MBP blue,
KWIK-MBP black (by agent label; other agents take other colours).

matplotlib is an optional dependency (``pip install 'strips_apprentice[plot]'``); only the Agg
canvas is used, so no display and no pyplot state is needed. The format is the output's suffix
(:data:`FIGURE_FORMATS`); the file is written as every output is (:mod:`strips_apprentice.files`).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from strips_apprentice.errors import ExperimentError
from strips_apprentice.experiments.store import ResultStore
from strips_apprentice.files import STDOUT, display_path, output_file

COLOURS = {"kwik": "#d62728", "mbp": "#1f4fd6", "kwik-mbp": "#000000"}
_OTHER_COLOURS = ("#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf")
_Z95 = 1.96

FIGURE_FORMATS = ("png", "svg", "pdf")
"""The figure formats, named by the output's suffix."""


@dataclass
class Series:
    """One agent in one panel: (trials x episodes) arrays, NaN past a trial's last episode."""

    utility: np.ndarray
    returns: np.ndarray
    traces: np.ndarray


@dataclass
class Panel:
    experiment: str
    problem: str
    title: str
    teacher_value: float | None
    series: dict[str, Series] = field(default_factory=dict)


def panels(store: ResultStore, study: str | None = None) -> list[Panel]:
    """The panels of the stored experiments (of one study, when given)."""
    experiments = [e for e in store.experiments() if study is None or e["study"] == study]
    out = []
    for experiment in experiments:
        rows: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
        for row in store.episodes(experiment["name"]):
            rows[(row["problem"], row["agent"])].append(row)
        spec = experiment["spec"]
        states = {t["problem"]: t["info"].get("states") for t in store.trials(experiment["name"])}
        for problem in spec["problem_ids"]:
            panel = Panel(experiment["name"], problem,
                          _title(spec["domain"], problem, states.get(problem)), None)
            for agent in spec["agents"]:
                agent_rows = rows.get((problem, agent["label"]))
                if not agent_rows:
                    continue
                panel.series[agent["label"]] = _series(agent_rows)
                values = [r["teacher_value"] for r in agent_rows if r["teacher_value"]
                          is not None]
                if values:
                    panel.teacher_value = values[0]
            if panel.series:
                out.append(panel)
    titles = [p.title for p in out]
    for panel in out:  # the same problem in two experiments: told apart by their names
        if titles.count(panel.title) > 1:
            panel.title = f"{panel.title}\n{panel.experiment}"
    return out


def _title(domain: str, problem: str, states: int | None) -> str:
    """``blocksworld p4, 125 states``: the domain (a shipped name, or the folder or file name of
    a path), the problem as the experiment file names it, the reachable states."""
    path = Path(domain)
    name = domain if path.suffix != ".pddl" else (
        path.parent.name if path.stem == "domain" and path.parent.name else path.stem)
    size = "" if states is None else f", {states:,} state{'s' * (states != 1)}"
    return f"{name} {problem}{size}"


def figure_format(output: str | Path) -> str:
    """The format of a figure file from its suffix (PNG for standard output or a device or FIFO
    without one); an unknown suffix is an error naming the file."""
    suffix = Path(output).suffix.lower().lstrip(".")
    if suffix in FIGURE_FORMATS:
        return suffix
    if not suffix and (str(output) == STDOUT or (Path(output).exists() and
                                                  not Path(output).is_file())):
        return "png"
    formats = ", ".join(f".{f}" for f in FIGURE_FORMATS)
    what = f"the suffix '.{suffix}' is" if suffix else "no suffix is"
    raise ExperimentError(f"{display_path(output)}: {what} no figure format: name it with "
                          f"one of {formats}")


def _series(rows: list[dict[str, Any]]) -> Series:
    trials = sorted({r["trial"] for r in rows})
    index = {t: i for i, t in enumerate(trials)}
    episodes = max(r["episode"] for r in rows)
    arrays = [np.full((len(trials), episodes), np.nan) for _ in range(3)]
    for r in rows:
        i, j = index[r["trial"]], r["episode"] - 1
        arrays[0][i, j] = r["expected_utility"]
        arrays[1][i, j] = r["return"]
        arrays[2][i, j] = r["trace"]
    return Series(*arrays)


def _mean_band(values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over trials and a 95% confidence band of it, per episode."""
    n = np.sum(~np.isnan(values), axis=0)
    mean = np.nanmean(values, axis=0)
    std = np.sqrt(np.nansum((values - mean) ** 2, axis=0) / np.maximum(n - 1, 1))
    half = np.where(n > 1, _Z95 * std / np.sqrt(np.maximum(n, 1)), 0.0)
    return mean, mean - half, mean + half


def colours(labels: list[str]) -> dict[str, str]:
    out, spare = {}, iter(_OTHER_COLOURS * 4)
    for label in labels:
        out[label] = COLOURS.get(label) or next(spare)
    return out


def plot_results(store: ResultStore, output: str | Path, study: str | None = None,
                 dpi: int = 110) -> Path:
    """Draw the plot matrix into ``output``, in the format of its suffix (:func:`figure_format`);
    returns the path."""
    figure_format(output)  # before any work
    return save_figure(draw_results(store, study), output, dpi)


def save_figure(figure: Any, output: str | Path, dpi: int = 110) -> Path:
    """Write a matplotlib figure to ``output`` in the format of its suffix
    (:func:`figure_format`), through :func:`~strips_apprentice.files.output_file` (a regular file
    replaced atomically, a device or FIFO written in place, the mode from the umask), with no
    date and no random ids: the same figure draws the same bytes."""
    form = figure_format(output)
    from matplotlib import rc_context

    metadata = {"png": {}, "svg": {"Date": None}, "pdf": {"CreationDate": None}}[form]
    with rc_context({"svg.hashsalt": "strips_apprentice"}), \
            output_file(output, binary=True) as handle:
        figure.savefig(handle, format=form, dpi=dpi, metadata=metadata)
    return Path(output)


def draw_results(store: ResultStore, study: str | None = None) -> Any:
    """The plot matrix as a matplotlib ``Figure`` (on an Agg canvas)."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.ticker import MaxNLocator
    except ImportError:
        raise ExperimentError("plots need matplotlib: pip install "
                              "'strips_apprentice[plot]'") from None
    drawn = panels(store, study)
    if not drawn:
        what = f"of study '{study}' " if study else ""
        raise ExperimentError(f"{display_path(store.path)} holds no finished trials {what}"
                              "to plot")
    labels = list(dict.fromkeys(label for p in drawn for label in p.series))
    colour = colours(labels)
    traced = [label for label in labels if any(
        label in p.series and np.nansum(p.series[label].traces) > 0 for p in drawn)]
    n_rows, n_cols = 2 + len(traced), len(drawn)
    figure = Figure(figsize=(4.6 * n_cols, 2.5 * n_rows + 0.8), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(n_rows, n_cols, squeeze=False, sharex="col")
    letters = "abcdefghijklmnopqrstuvwxyz"
    for col, panel in enumerate(drawn):
        top = axes[0][col]
        top.set_title(panel.title, fontsize=10)
        for label, series in panel.series.items():
            episodes = np.arange(1, series.utility.shape[1] + 1)
            cumulative = np.cumsum(series.returns, axis=1)
            for ax, values, x in (
                    (axes[0][col], series.utility, episodes),
                    (axes[1][col], np.hstack([np.zeros((len(cumulative), 1)), cumulative]),
                     np.arange(0, len(episodes) + 1))):
                mean, low, high = _mean_band(values)
                ax.plot(x, mean, color=colour[label], lw=1.4,
                        label=f"{label} ({series.utility.shape[0]} trials)")
                ax.fill_between(x, low, high, color=colour[label], alpha=0.15, lw=0)
        longest = max(s.utility.shape[1] for s in panel.series.values())
        if panel.teacher_value is not None:
            axes[0][col].axhline(panel.teacher_value, color="grey", ls="--", lw=1,
                                 label="V_T(s0)")
            span = np.arange(0, longest + 1)
            (teacher,) = axes[1][col].plot(span, span * panel.teacher_value, color="grey",
                                           ls="--", lw=1, label="teacher: e V_T(s0)")
            axes[1][col].legend(handles=[teacher], fontsize=7, loc="best")
        for row, label in enumerate(traced, start=2):
            ax = axes[row][col]
            traces = panel.series.get(label)
            if traces is None:
                ax.text(0.5, 0.5, f"no {label} trials", ha="center", va="center",
                        transform=ax.transAxes, color="grey")
                continue
            share = np.nanmean(traces.traces, axis=0)
            ax.bar(np.arange(1, len(share) + 1), share, width=0.8, color=colour[label])
            ax.set_ylim(0, 1.05)
        axes[-1][col].set_xlabel("episode")
        axes[-1][col].xaxis.set_major_locator(MaxNLocator(integer=True))  # episodes are whole
        axes[0][col].legend(fontsize=7, loc="best")
    row_names = ["U_A(s0)", "cumulative reward"] + [f"traces: {t}" for t in traced]
    for row, name in enumerate(row_names):
        axes[row][0].set_ylabel(f"({letters[row]}) {name}", fontsize=9)
    for ax in axes.ravel():
        ax.tick_params(labelsize=8)
        ax.grid(alpha=0.25)
    return figure
