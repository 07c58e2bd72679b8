"""What a study measured, per experiment, problem and agent: the numbers section 4.2's claims
are about, and the check of the proof of Theorem 2 on every stored episode."""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from strips_apprentice.agent import ProtocolSettings
from strips_apprentice.errors import ExperimentError
from strips_apprentice.experiments.cases import theorem_violations
from strips_apprentice.experiments.store import ResultStore


@dataclass(frozen=True)
class AgentSummary:
    """Over the finished trials of one agent on one problem.

    ``first_near`` is, per trial, the first episode whose plan is worth V_T(s0) - epsilon on
    the true model (V_A, exact), None where none was; ``below`` counts the episodes with
    V_A(s0) < V_T(s0) - epsilon (what Definition 3's TI bound bounds); ``dont_knows_per_episode``
    is K's growth per episode over the last half of the episodes.
    """

    experiment: str
    problem: str
    agent: str
    trials: int
    episodes: int
    traces: tuple[int, ...]
    first_near: tuple[int | None, ...]
    below: tuple[int, ...]
    last_return: float
    dont_knows_per_episode: float
    cases: Counter[str] = field(default_factory=Counter)
    violations: tuple[str, ...] = ()

    @property
    def one_trace(self) -> int:
        return sum(t == 1 for t in self.traces)

    def first_near_median(self) -> float | None:
        reached = [f for f in self.first_near if f is not None]
        return float(np.median(reached)) if reached else None

    def __repr__(self) -> str:  # one line, not the per-trial tuples
        near = self.first_near_median()
        return (f"AgentSummary({self.experiment} {self.problem} {self.agent}: {self.trials} "
                f"trials of {self.episodes} episodes, {sum(self.traces)} traces, near the "
                f"teacher at episode {'-' if near is None else f'{near:g}'} (median), "
                f"{len(self.violations)} violations)")


@dataclass(frozen=True)
class TrialSettings:
    """The settings a trial ran with, as its run resolved them (epsilon a number, even where
    the experiment file left it to the default): read from the database, never assumed."""

    protocol: str
    epsilon: float
    k: float


def trial_settings(trial: dict[str, Any], episodes: list[dict[str, Any]]) -> TrialSettings:
    """From a ``trials`` row: ``info["protocol"]``, what the runner stores; for a row without
    it, epsilon from the stored line-8 thresholds (V_T - threshold = ((k-1)/k) epsilon) and the
    library's own resolution of the file's protocol table for the rest."""
    stored = trial["info"].get("protocol")
    if stored is not None and stored.get("epsilon") is not None:
        return TrialSettings(stored["protocol"], float(stored["epsilon"]), float(stored["k"]))
    protocol = ProtocolSettings(**dict(stored or {}))
    margins = [r["teacher_value"] - r["trace_threshold"] for r in episodes
               if r["teacher_value"] is not None and r["trace_threshold"] is not None]
    if not margins:
        raise ExperimentError(f"trial {trial['trial']} of {trial['agent']} on "
                              f"{trial['problem']} ({trial['experiment']}) stores neither its "
                              "epsilon nor a trace threshold to recover it from")
    return TrialSettings(protocol.protocol, float(np.median(margins)) / protocol.threshold_ratio,
                         protocol.k)


def summarize(store: ResultStore, study: str | None = None) -> list[AgentSummary]:
    """Per experiment, problem and agent; each trial judged with its own resolved epsilon and
    k (:func:`trial_settings`)."""
    out = []
    for experiment in store.experiments():
        if study is not None and experiment["study"] != study:
            continue
        spec = experiment["spec"]
        groups: dict[tuple[str, str], dict[int, list[dict[str, Any]]]] = defaultdict(
            lambda: defaultdict(list))
        for row in store.episodes(experiment["name"]):
            groups[(row["problem"], row["agent"])][row["trial"]].append(row)
        settings: dict[tuple[str, str, int], TrialSettings] = {}
        for trial in store.trials(experiment["name"]):
            rows = groups[(trial["problem"], trial["agent"])][trial["trial"]]
            settings[(trial["problem"], trial["agent"], trial["trial"])] = trial_settings(
                trial, rows)
        for problem in spec["problem_ids"]:
            for agent in spec["agents"]:
                trials = groups.get((problem, agent["label"]))
                if trials:
                    out.append(_agent_summary(
                        experiment["name"], problem, agent["label"], trials,
                        {t: settings[(problem, agent["label"], t)] for t in trials}))
    return out


def _agent_summary(experiment: str, problem: str, agent: str,
                   trials: dict[int, list[dict[str, Any]]],
                   settings: dict[int, TrialSettings]) -> AgentSummary:
    traces: list[int] = []
    first: list[int | None] = []
    below: list[int] = []
    last: list[float] = []
    growth: list[float] = []
    cases: Counter[str] = Counter()
    violations: list[str] = []
    for trial, rows in trials.items():
        epsilon = settings[trial].epsilon
        rows.sort(key=lambda r: r["episode"])
        traces.append(sum(r["trace"] for r in rows))
        near = [r["episode"] for r in rows if r["teacher_value"] is not None and r[
            "agent_value"] is not None and r["agent_value"] >= r["teacher_value"] - epsilon]
        first.append(near[0] if near else None)
        below.append(sum(1 for r in rows if r["teacher_value"] is not None and r[
            "agent_value"] is not None and r["agent_value"] < r["teacher_value"] - epsilon))
        last.extend(r["return"] for r in rows[-5:])
        half = rows[len(rows) // 2:]
        if len(half) > 1:
            growth.append((half[-1]["dont_knows"] - half[0]["dont_knows"]) / (len(half) - 1))
        cases.update(r["theorem_case"] for r in rows if r["theorem_case"])
        violations.extend(theorem_violations(rows, settings[trial].protocol, epsilon,
                                             settings[trial].k))
    return AgentSummary(
        experiment, problem, agent, len(trials), max(len(r) for r in trials.values()),
        tuple(traces), tuple(first), tuple(below), float(np.mean(last)),
        float(np.mean(growth)) if growth else 0.0, cases, tuple(violations))


def format_summary(summaries: list[AgentSummary]) -> str:
    """Two tables: the agents' numbers, and the episodes per case of Theorem 2's proof."""
    head = (f"{'experiment':<22} {'problem':<7} {'agent':<20} {'trials':>6} {'eps':>4} "
            f"{'traces':>6} {'[min,max]':>9} {'1 trace':>7} {'V_A>=V_T-e':>10} {'never':>5} "
            f"{'V_A<V_T-e':>9} {'last5 ret':>9} {'dK/ep':>6} {'violations':>10}")
    lines = [head, "-" * len(head)]
    for s in summaries:
        median = s.first_near_median()
        never = sum(f is None for f in s.first_near)
        lines.append(
            f"{s.experiment:<22} {s.problem:<7} {s.agent:<20} {s.trials:>6} {s.episodes:>4} "
            f"{np.mean(s.traces):>6.2f} {f'[{min(s.traces)},{max(s.traces)}]':>9} "
            f"{s.one_trace:>7} {'-' if median is None else f'{median:g}':>10} {never:>5} "
            f"{np.mean(s.below):>9.1f} {s.last_return:>9.2f} {s.dont_knows_per_episode:>6.2f} "
            f"{len(s.violations):>10}")
    names = sorted({c for s in summaries for c in s.cases})
    if names:
        lines.append("")
        short = {c: c.replace("explore-", "xpl-").replace("optimistic", "opt").replace(
            "pessimistic", "pes").replace("-no-trace", "-n").replace("-trace", "-t")
            for c in names}
        head = f"{'episodes per case':<51}" + "".join(f" {short[c]:>9}" for c in names)
        lines += [head, "-" * len(head)]
        for s in summaries:
            lines.append(f"{s.experiment:<22} {s.problem:<7} {s.agent:<20}" + "".join(
                f" {s.cases.get(c, 0):>9}" for c in names))
        lines.append("(cases: explain/exploit/xpl = explore, opt/pes = optimistic/pessimistic "
                     "U_A, -t/-n = with/without a trace)")
    for s in summaries:
        for v in s.violations[:5]:
            lines.append(f"violation: {s.experiment}: {v}")
    return "\n".join(lines)
