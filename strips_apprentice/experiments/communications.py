"""The communications study (issue 21): per domain, protocol and agent, what the teacher had to
learn of the student and what the student got for it, from any results database.

A row per (domain, protocol, agent) of a study whose experiments each run one protocol (the
shipped ``communications`` study: ``domains/*/experiments/communications-*.toml``): the mean
traces per trial, the first episode whose plan is within epsilon of the teacher
(V_A(s0) >= V_T(s0) - epsilon, with epsilon as each trial ran with it; "never" counted apart),
the mean cumulative reward over the run, the mean numbers the teacher learned of the student
per trial (``told``: U_A, P_A or the return once per episode, the watched steps, or the whole
model each episode), and how many traces came where the student's model undervalued the
teacher's policy (U_T < V_T - epsilon/k, Definition 5: a trace guaranteed to teach; recorded by
the value, goal-probability and equivalence-query protocols).

:func:`plot_communications` draws a row per domain: the cumulative reward per episode of every
protocol (KWIK-MBP solid, MBP dashed), the traces per trial, and what the teacher learned (log
scale), reusing the Figure 2 plot's bands and file handling.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from strips_apprentice.errors import ExperimentError
from strips_apprentice.experiments.plot import _mean_band, figure_format, save_figure
from strips_apprentice.experiments.store import ResultStore
from strips_apprentice.files import display_path

PROTOCOL_ORDER = ("value", "no-communication", "observation", "goal-probability",
                  "equivalence-query", "autonomous")
_PROTOCOL_COLOURS = dict(zip(PROTOCOL_ORDER, ("#000000", "#d62728", "#ff7f0e", "#2ca02c",
                                              "#1f4fd6", "#7f7f7f"), strict=True))


@dataclass(frozen=True)
class CommunicationRow:
    domain: str
    protocol: str
    agent: str
    trials: int
    traces: float
    first_within: float | None
    """Mean first episode within epsilon over the trials that got there (None: none did)."""
    never_within: int
    """Trials whose plan never came within epsilon."""
    cumulative: float
    told: float
    useful_traces: float | None
    """The share of traces with U_T < V_T - epsilon/k (None where U_T is not recorded or
    there was no trace)."""
    curve: np.ndarray
    """(trials, episodes + 1) cumulative rewards, from 0."""


def _domain(name: str) -> str:
    return name.split("-communications-")[0]


def communication_rows(store: ResultStore, study: str = "communications"
                       ) -> list[CommunicationRow]:
    out = []
    for experiment in store.experiments():
        if experiment["study"] != study:
            continue
        protocol = dict(experiment["spec"]["protocol"]).get("protocol", "value")
        tolerance = {}
        for trial in store.trials(experiment["name"]):
            p = trial["info"].get("protocol") or {}
            tolerance[(trial["agent"], trial["trial"])] = (float(p["epsilon"]), float(p["k"]))
        by_agent: dict[str, dict[int, list[dict[str, Any]]]] = defaultdict(
            lambda: defaultdict(list))
        for row in store.episodes(experiment["name"]):
            by_agent[row["agent"]][row["trial"]].append(row)
        for agent, trials in by_agent.items():
            traces, firsts, cumulative, told, curves = [], [], [], [], []
            useful = total_traces = 0
            for trial_id, rows in trials.items():
                rows.sort(key=lambda r: r["episode"])
                epsilon, k = tolerance[(agent, trial_id)]
                traces.append(sum(r["trace"] for r in rows))
                within = [r["episode"] for r in rows if r["agent_value"] is not None
                          and r["teacher_value"] is not None
                          and r["agent_value"] >= r["teacher_value"] - epsilon - 1e-9]
                firsts.append(within[0] if within else None)
                returns = np.array([r["return"] for r in rows])
                cumulative.append(float(returns.sum()))
                curves.append(np.concatenate([[0.0], np.cumsum(returns)]))
                told.append(sum(r["told"] for r in rows))
                for r in rows:
                    if r["trace"] and r["teacher_in_model"] is not None:
                        total_traces += 1
                        useful += r["teacher_in_model"] < r["teacher_value"] - epsilon / k
            reached = [f for f in firsts if f is not None]
            length = max(len(c) for c in curves)
            curve = np.full((len(curves), length), np.nan)
            for i, c in enumerate(curves):
                curve[i, :len(c)] = c
            out.append(CommunicationRow(
                _domain(experiment["name"]), protocol, agent, len(trials),
                float(np.mean(traces)), float(np.mean(reached)) if reached else None,
                len(firsts) - len(reached), float(np.mean(cumulative)), float(np.mean(told)),
                useful / total_traces if total_traces else None, curve))
    order = {p: i for i, p in enumerate(PROTOCOL_ORDER)}
    out.sort(key=lambda r: (r.domain, order.get(r.protocol, 99), r.agent))
    return out


def format_communications(rows: list[CommunicationRow]) -> str:
    """The study's table in Markdown."""
    lines = ["| domain | protocol | agent | trials | traces | first within epsilon (never) "
             "| cumulative reward | teacher learned (numbers) | useful traces |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        first = "-" if r.first_within is None else f"{r.first_within:.1f}"
        useful = "-" if r.useful_traces is None else f"{100 * r.useful_traces:.0f}%"
        lines.append(f"| {r.domain} | {r.protocol} | {r.agent} | {r.trials} | {r.traces:.2f} "
                     f"| {first} ({r.never_within}) | {r.cumulative:.1f} | {r.told:,.0f} "
                     f"| {useful} |")
    return "\n".join(lines)


def plot_communications(store: ResultStore, output: str | Path,
                        study: str = "communications", dpi: int = 110) -> Path:
    """A row per domain: (a) cumulative reward per episode per protocol, (b) traces per
    trial, (c) what the teacher learned per trial (log scale); in the format of ``output``'s
    suffix."""
    figure_format(output)  # before any work
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise ExperimentError("plots need matplotlib: pip install "
                              "'strips_apprentice[plot]'") from None
    rows = communication_rows(store, study)
    if not rows:
        raise ExperimentError(f"{display_path(store.path)} holds no trials of study '{study}'")
    domains = list(dict.fromkeys(r.domain for r in rows))
    agents = list(dict.fromkeys(r.agent for r in rows))
    figure = Figure(figsize=(15, 3.3 * len(domains) + 0.6), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(len(domains), 3, squeeze=False)
    styles = ("-", "--", ":", "-.")
    width = 0.8 / max(len(agents), 1)
    for i, domain in enumerate(domains):
        mine = [r for r in rows if r.domain == domain]
        protocols = list(dict.fromkeys(r.protocol for r in mine))
        for r in mine:
            colour = _PROTOCOL_COLOURS.get(r.protocol, "#8c564b")
            mean, low, high = _mean_band(r.curve)
            x = np.arange(len(mean))
            style = styles[agents.index(r.agent) % len(styles)]
            axes[i][0].plot(x, mean, color=colour, ls=style, lw=1.3,
                            label=f"{r.protocol} {r.agent}")
            axes[i][0].fill_between(x, low, high, color=colour, alpha=0.08, lw=0)
            j = protocols.index(r.protocol)
            offset = (agents.index(r.agent) - (len(agents) - 1) / 2) * width
            hatch = None if agents.index(r.agent) == 0 else "//"
            axes[i][1].bar(j + offset, r.traces, width, color=colour, hatch=hatch,
                           edgecolor="white")
            if r.told > 0:  # nothing learned (autonomous): no bar on the log scale
                axes[i][2].bar(j + offset, r.told, width, color=colour, hatch=hatch,
                               edgecolor="white")
        axes[i][0].set_ylabel(f"{domain}\n(a) cumulative reward", fontsize=9)
        axes[i][1].set_ylabel("(b) traces per trial", fontsize=9)
        axes[i][2].set_ylabel("(c) teacher learned (numbers)", fontsize=9)
        axes[i][2].set_yscale("log")
        for ax in axes[i][1:]:
            ax.set_xticks(range(len(protocols)), protocols, rotation=25, fontsize=7,
                          ha="right")
        axes[i][0].set_xlabel("episode", fontsize=8)
        axes[i][0].legend(fontsize=6, ncol=2, loc="best")
    axes[0][1].set_title(" / ".join(f"{a} ({'solid' if n == 0 else 'hatched'})"
                                    for n, a in enumerate(agents)), fontsize=8)
    for ax in axes.ravel():
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.25)
    return save_figure(figure, output, dpi)
