"""The cases of an episode in the proof of Theorem 2 (the explore-exploit-explain lemma behind
Theorem 1), from U_A(s0), V_A(s0), V_T(s0), epsilon and k.

With ``tol = epsilon / k`` and the trace threshold ``V_T - ((k-1)/k) epsilon`` of Algorithm 1:

- ``explain``: ``|U_A - V_A| <= tol`` and ``V_A < V_T - epsilon``. Then ``U_A`` is below the
  threshold, so the value protocol gives a trace; ``explain-no-trace`` cannot happen there.
- ``exploit``: ``|U_A - V_A| <= tol`` and ``V_A >= V_T - epsilon``; with or without a trace
  (``exploit-trace`` when U_A is below the threshold all the same).
- ``explore``: ``|U_A - V_A| > tol``; ``optimistic`` when ``U_A > V_A + tol`` (the classical
  exploration of KWIK), ``pessimistic`` when ``V_A > U_A + tol``; with or without a trace. An
  ``explore-pessimistic-no-trace`` episode has ``V_A > V_T - epsilon``.

Every trace of the value protocol needs ``U_T < V_T - tol`` (Definition 5, property iii).
:func:`theorem_violations` checks all of it, and the trace rule of line 8, on stored episodes.
Without a teacher (the autonomous protocol) only the accuracy is told: ``accurate`` or
``explore-optimistic`` / ``explore-pessimistic``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

CASES = ("explain-trace", "explain-no-trace", "exploit-trace", "exploit-no-trace",
         "explore-optimistic-trace", "explore-optimistic-no-trace",
         "explore-pessimistic-trace", "explore-pessimistic-no-trace",
         "accurate", "explore-optimistic", "explore-pessimistic")
_SLACK = 1e-9  # float noise in exact values compared with exact values


def theorem_case(expected_utility: float, agent_value: float | None,
                 teacher_value: float | None, trace: bool, epsilon: float,
                 k: float) -> str | None:
    """The episode's case (one of :data:`CASES`); None without V_A."""
    if agent_value is None:
        return None
    u, v, tol = expected_utility, agent_value, epsilon / k
    accurate = abs(u - v) <= tol + _SLACK
    direction = "optimistic" if u > v else "pessimistic"
    if teacher_value is None:
        return "accurate" if accurate else f"explore-{direction}"
    suffix = "trace" if trace else "no-trace"
    if accurate:
        kind = "explain" if v < teacher_value - epsilon - _SLACK else "exploit"
        return f"{kind}-{suffix}"
    return f"explore-{direction}-{suffix}"


def theorem_violations(episodes: Iterable[Mapping[str, Any]], protocol: str, epsilon: float,
                       k: float) -> list[str]:
    """What the proof of Theorem 2 and line 8 of Algorithm 1 rule out, found in stored
    episodes (rows with ``expected_utility``, ``agent_value``, ``teacher_value``,
    ``teacher_in_model``, ``trace``, ``theorem_case``): empty when all holds. Only the value
    protocol's episodes are checked."""
    if protocol != "value":
        return []
    out = []
    threshold_margin = (k - 1) / k * epsilon
    for row in episodes:
        where = (f"{row.get('agent')} {row.get('problem')} trial {row.get('trial')} "
                 f"episode {row.get('episode')}")
        u, v_t, trace = row["expected_utility"], row["teacher_value"], bool(row["trace"])
        case = row["theorem_case"]
        if v_t is None:
            out.append(f"{where}: no V_T under the value protocol")
            continue
        if trace != (u < v_t - threshold_margin):
            out.append(f"{where}: trace {trace} with U_A {u:.6g} against the line-8 "
                       f"threshold {v_t - threshold_margin:.6g}")
        if trace and not row["teacher_in_model"] < v_t - epsilon / k + _SLACK:
            out.append(f"{where}: a trace with U_T {row['teacher_in_model']:.6g} not below "
                       f"V_T - epsilon/k (Definition 5)")
        if case == "explain-no-trace":
            out.append(f"{where}: an explain episode without a trace")
        if case == "explore-pessimistic-no-trace" and not row["agent_value"] > \
                v_t - epsilon - _SLACK:
            out.append(f"{where}: explore (pessimistic, no trace) with V_A "
                       f"{row['agent_value']:.6g} <= V_T - epsilon")
    return out
