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
    protocol's episodes are checked here; the goal-probability and equivalence-query protocols'
    trace rules by :func:`communication_violations`."""
    if protocol in ("goal-probability", "equivalence-query"):
        return communication_violations(episodes, protocol, epsilon, k)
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


def communication_violations(episodes: Iterable[Mapping[str, Any]], protocol: str,
                             epsilon: float, k: float) -> list[str]:
    """The trace rules of the goal-probability protocol (a trace iff P_A < the stored threshold
    P_T - ((k-1)/k) epsilon_G, both probabilities in [0, 1]) and of the equivalence query (a
    trace iff U_T < V_T - epsilon/k and V_A < V_T - epsilon, so that every trace shows a
    pessimistic mistake, Definition 5), found in stored episodes: empty when all holds."""
    out = []
    for row in episodes:
        where = (f"{row.get('agent')} {row.get('problem')} trial {row.get('trial')} "
                 f"episode {row.get('episode')}")
        trace, v_t = bool(row["trace"]), row["teacher_value"]
        if protocol == "goal-probability":
            p_a, p_t = row["goal_probability"], row["teacher_goal_probability"]
            threshold = row["trace_threshold"]
            if p_a is None or p_t is None or threshold is None:
                out.append(f"{where}: no goal probabilities under the goal-probability protocol")
                continue
            if not (-_SLACK <= p_a <= 1 + _SLACK and -_SLACK <= p_t <= 1 + _SLACK):
                out.append(f"{where}: a goal probability outside [0, 1] ({p_a}, {p_t})")
            if trace != (p_a < threshold):
                out.append(f"{where}: trace {trace} with P_A {p_a:.6g} against the threshold "
                           f"{threshold:.6g}")
            continue
        u_t, v_a = row["teacher_in_model"], row["agent_value"]
        if v_t is None or u_t is None or v_a is None:
            out.append(f"{where}: no U_T, V_A or V_T under the equivalence query")
            continue
        wanted = u_t < v_t - epsilon / k and v_a < v_t - epsilon
        if trace != wanted:
            out.append(f"{where}: trace {trace} with U_T {u_t:.6g}, V_A {v_a:.6g} against "
                       f"V_T - epsilon/k {v_t - epsilon / k:.6g} and V_T - epsilon "
                       f"{v_t - epsilon:.6g}")
    return out
