"""Saved learners: what an agent learned, in a file that starts another agent on any problem of
the same domain.

The paper's learners are relational (section 3.1): preconditions are conjunctions over a
schema's lifted literals, outcome probabilities are per schema (or per lifted part of its
effect), reward weights per lifted reward term. None of that names an object of the problem, so
what is learned with 4 blocks holds with 8. The file is plain JSON, versioned
(:data:`FORMAT`, :data:`VERSION`), never a pickle:

- ``domain``: the domain's name and every schema's signature: its parameters, its lifted
  literals (the learners' features, :mod:`strips_apprentice.learning.features`) and its effect
  as written. Loading refuses a file whose domain or schemas differ, naming the first
  difference.
- ``settings``: the learners (precondition, outcome and reward learner, granularity), the
  sample size m and what was hidden; they must be the loading agent's.
- ``learners``: per schema, the precondition learner's state (MBP: the conjunction kept;
  KWIK: the surviving hypotheses and the failure counts per input; KWIK-MB: the variables'
  states, pairs and failure counts); per lifted part, the outcome counts and the snapshot
  predicted from; the reward learner's sums ``sum x x^T`` and ``sum r x`` per named feature.
- ``learned_on``: the problems the learners saw, with the steps observed on each.

The counts K, M and P (Definitions 1, 2 and 5) are not saved: they restart in every run.
Tabular outcome learners (one distribution per state and ground action) are tied to one
problem's states and load only on that problem.

On the same problem, a loaded agent predicts exactly what the saving agent predicted, so it
makes the same decisions (with a finite horizon, bitwise; with an infinite one the planner's
warm start is not saved and values agree to its tolerance).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from strips_apprentice.errors import InputFileError, ProtocolError, SourceLocation
from strips_apprentice.files import write_atomically
from strips_apprentice.language.writer import write_effect
from strips_apprentice.learning import (
    KWIKConjunction,
    KWIKLinearRegression,
    KWIKMBDisjunction,
    MBPConjunction,
    PreconditionLearner,
)

if TYPE_CHECKING:
    from strips_apprentice.agent.agents import Agent

FORMAT = "strips-apprentice-learners"
VERSION = 1


# ---------------------------------------------------------------------- signature
def domain_signature(agent: Agent) -> dict[str, Any]:
    """The domain's name and each schema's parameters, lifted literals and effect."""
    domain = agent.env.task.domain
    schemas = []
    for action in domain.actions:
        feats = agent.features[action.name]
        schemas.append({
            "name": action.name,
            "parameters": [f"{p.name} - {p.type}" for p in action.parameters],
            "literals": feats.literal_names(),
            "effect": write_effect(action.effect)})
    return {"name": domain.name, "schemas": schemas}


def _signature_difference(saved: dict[str, Any], mine: dict[str, Any]) -> str | None:
    """The first difference between two signatures, in words; None if they agree."""
    if saved["name"] != mine["name"]:
        return f"they are for domain '{saved['name']}', not '{mine['name']}'"
    theirs = {s["name"]: s for s in saved["schemas"]}
    ours = {s["name"]: s for s in mine["schemas"]}
    for name in ours:
        if name not in theirs:
            return f"schema '{name}' is not in the file"
    for name in theirs:
        if name not in ours:
            return f"the file has a schema '{name}' the domain does not have"
    for name, our in ours.items():
        their = theirs[name]
        for key in ("parameters", "literals", "effect"):
            if their[key] == our[key]:
                continue
            if isinstance(our[key], list):
                for i, (a, b) in enumerate(zip(their[key], our[key], strict=False)):
                    if a != b:
                        return (f"schema '{name}': {key[:-1]} {i + 1} is {a} in the file, "
                                f"{b} in the domain")
                return (f"schema '{name}': the file has {len(their[key])} {key}, the domain "
                        f"{len(our[key])}")
            return f"schema '{name}': the effect is {their[key]} in the file, {our[key]} here"
    return None


def _settings(agent: Agent) -> dict[str, Any]:
    s = agent.settings
    return {"preconditions": s.preconditions if agent.learn_preconditions else None,
            "outcomes": s.outcomes if agent.learn_probabilities else None,
            "granularity": s.granularity if agent.learn_probabilities else None,
            "rewards": s.rewards if agent.learn_rewards else None,
            "samples": agent.samples if agent.learn_probabilities else None}


# ---------------------------------------------------------------------- to plain data
def _precondition_state(learner: PreconditionLearner) -> dict[str, Any]:
    if isinstance(learner, MBPConjunction):
        return {"kind": "mbp", "hypothesis": [int(v) for v in learner.hypothesis]}
    if isinstance(learner, KWIKConjunction):
        return {"kind": "kwik", "size": learner.size, "never_alive": learner.never_alive,
                "live": [int(v) for v in learner.live],
                "failures": [[cast(int, k), n] for k, n in learner.failures.items()],
                "positive": sorted(cast(int, k) for k in learner.positive)}
    if isinstance(learner, KWIKMBDisjunction):
        return {"kind": "kwik-mb", "state": [int(v) for v in learner.state],
                "pairs": [list(p) for p in learner.pairs],
                "failures": [[k.hex(), n] for k, n in learner.failures.items()],
                "positive": sorted(k.hex() for k in learner.positive)}
    raise ProtocolError(f"no saved form for the precondition learner '{learner.kind}'")


def learners_data(agent: Agent, problem: str | None = None) -> dict[str, Any]:
    """The agent's learners as plain data (the file's content)."""
    env = agent.env
    name = problem if problem is not None else env.problem.name
    history = [*agent.learned_on, {"problem": name, "observed_steps": agent.counts.steps}]
    data: dict[str, Any] = {
        "format": FORMAT, "version": VERSION, "domain": domain_signature(agent),
        "settings": _settings(agent), "learned_on": history}
    learners: dict[str, Any] = {
        "preconditions": {n: _precondition_state(lr)
                          for n, lr in agent.precondition_learners.items()}}
    outcome = agent.outcome_learner
    if outcome is not None:
        parts = env.parts
        schemas = [a.name for a in env.task.domain.actions]
        rows = []
        for key in range(outcome.n_keys):
            if agent.settings.granularity == "tabular":
                ident: dict[str, Any] = {"key": key}
            else:
                ident = {"schema": schemas[int(parts.part_schema[key])],
                         "lifted": int(parts.lifted[key])}
            width = int(outcome.n_branches[key])
            rows.append(ident | {"branches": width,
                                 "no_change": int(outcome.no_change[key]),
                                 "counts": outcome.counts[key, :width].tolist(),
                                 "snapshot": outcome.snapshot[key, :width].tolist()})
        learners["outcomes"] = rows
        if agent.settings.granularity == "tabular":
            learners["tabular_problem"] = {"problem": env.problem.name,
                                           "states": len(env.states),
                                           "actions": env.n_actions}
    reward = agent.reward_learner
    if reward is not None:
        gram = reward.covariance - (reward.ridge * np.eye(reward.n_features)
                                    if isinstance(reward, KWIKLinearRegression) else 0.0)
        learners["rewards"] = {
            "features": list(env.reward_names), "ridge": reward.ridge,
            "observations": reward.observations, "gram": gram.tolist(),
            "covariance": reward.covariance.tolist(), "target": reward.target.tolist(),
            "weights": reward.weights.tolist(), "inverse": reward._inverse.tolist()}
    data["learners"] = learners
    return data


def save_learners(agent: Agent, path: str | Path) -> Path:
    """Write the agent's learners to ``path`` atomically (a killed run leaves the last
    complete file); returns the file written."""
    return write_atomically(path, json.dumps(learners_data(agent), indent=1) + "\n")


# ---------------------------------------------------------------------- reading
class SavedLearners:
    """A checked learners file: its data and where it came from (for located errors)."""

    def __init__(self, data: dict[str, Any], path: str, text: str) -> None:
        self.data, self.path, self.text = data, path, text

    @property
    def learned_on(self) -> list[dict[str, Any]]:
        return list(self.data["learned_on"])

    def error(self, keys: tuple[str | int, ...], message: str) -> InputFileError:
        """An error at the JSON value under ``keys``: located at the line of its last key."""
        position = 0
        for key in keys:
            if isinstance(key, str):
                found = self.text.find(json.dumps(key), position)
                if found >= 0:
                    position = found
        line = self.text.count("\n", 0, position) + 1
        start = self.text.rfind("\n", 0, position) + 1
        end = self.text.find("\n", position)
        source = self.text[start:end if end >= 0 else len(self.text)]
        where = ".".join(str(k) for k in keys) or "the file"
        return InputFileError(f"{where}: {message}",
                              SourceLocation(self.path, line, position - start + 1, source))


def read_learners(path: str | Path) -> SavedLearners:
    """Read a learners file; a file that is missing, unreadable, truncated or not of this
    format gives an :class:`InputFileError` located in it."""
    path = Path(path)
    shown = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputFileError(f"{shown}: no such learners file") from None
    except UnicodeDecodeError as error:
        raise InputFileError(f"{shown}: not a learners file (not UTF-8 text: {error.reason} "
                             f"at byte {error.start})") from None
    except OSError as error:
        raise InputFileError(f"{shown}: cannot read: {error.strerror}") from None
    return parse_learners(text, shown)


def parse_learners(text: str, path: str = "<learners>") -> SavedLearners:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        lines = text.splitlines()
        source = lines[error.lineno - 1] if 0 < error.lineno <= len(lines) else ""
        ends_early = error.pos >= len(text.rstrip()) or error.msg.startswith("Unterminated")
        what = f"{error.msg}: the file ends early (truncated?)" if ends_early else error.msg
        raise InputFileError(f"not a learners file: {what}",
                             SourceLocation(path, error.lineno, error.colno, source)) from None
    saved = SavedLearners(data if isinstance(data, dict) else {}, path, text)
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise saved.error(("format",) if isinstance(data, dict) and "format" in data else (),
                          f"not a learners file (expected \"format\": \"{FORMAT}\")")
    version = data.get("version")
    if version != VERSION:
        raise saved.error(("version",), f"learners file version {version!r}; this version of "
                                        f"strips_apprentice reads version {VERSION}")
    _check_shape(saved)
    return saved


_STR, _INT, _LIST, _DICT = str, int, list, dict


def _need(saved: SavedLearners, keys: tuple[str | int, ...], value: Any, kind: Any) -> Any:
    ok = isinstance(value, kind) and not (kind in (int, float) and isinstance(value, bool))
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        ok = True
    if not ok:
        names = {str: "a string", int: "an integer", float: "a number", list: "a list",
                 dict: "an object", bool: "true or false"}
        shown = kind if isinstance(kind, tuple) else (kind,)
        raise saved.error(keys, f"expected {' or '.join(names.get(k, str(k)) for k in shown)}")
    return value


def _get(saved: SavedLearners, obj: dict[str, Any], keys: tuple[str | int, ...],
         kind: Any) -> Any:
    name = keys[-1]
    if not isinstance(obj, dict) or name not in obj:
        raise saved.error(keys[:-1], f"missing \"{name}\"")
    return _need(saved, keys, obj[name], kind)


def _numbers(saved: SavedLearners, values: Any, keys: tuple[str | int, ...], kind: Any,
             length: int | None = None) -> list[Any]:
    _need(saved, keys, values, list)
    for value in values:
        _need(saved, keys, value, kind)
    if length is not None and len(values) != length:
        raise saved.error(keys, f"expected {length} entries, not {len(values)}")
    return values


def _check_shape(saved: SavedLearners) -> None:
    """Every key the loader reads is there with the right kind of value."""
    data = saved.data
    domain = _get(saved, data, ("domain",), dict)
    _get(saved, domain, ("domain", "name"), str)
    for i, schema in enumerate(_get(saved, domain, ("domain", "schemas"), list)):
        _need(saved, ("domain", "schemas", i), schema, dict)
        _get(saved, schema, ("domain", "schemas", i, "name"), str)
        for key in ("parameters", "literals"):
            _numbers(saved, _get(saved, schema, ("domain", "schemas", i, key), list),
                     ("domain", "schemas", i, key), str)
        _get(saved, schema, ("domain", "schemas", i, "effect"), str)
    settings = _get(saved, data, ("settings",), dict)
    for key in ("preconditions", "outcomes", "granularity", "rewards"):
        if key not in settings:
            raise saved.error(("settings",), f"missing \"{key}\"")
        _need(saved, ("settings", key), settings[key], (str, type(None)))
    _need(saved, ("settings", "samples"), settings.get("samples"), (int, type(None)))
    for i, entry in enumerate(_get(saved, data, ("learned_on",), list)):
        _get(saved, entry, ("learned_on", i, "problem"), str)
        _get(saved, entry, ("learned_on", i, "observed_steps"), int)
    learners = _get(saved, data, ("learners",), dict)
    for name, state in _get(saved, learners, ("learners", "preconditions"), dict).items():
        _check_precondition(saved, ("learners", "preconditions", name), state)
    if "outcomes" in learners:
        for i, row in enumerate(_get(saved, learners, ("learners", "outcomes"), list)):
            keys: tuple[str | int, ...] = ("learners", "outcomes", i)
            _need(saved, keys, row, dict)
            width = _get(saved, row, (*keys, "branches"), int)
            _get(saved, row, (*keys, "no_change"), int)
            if "key" in row:
                _get(saved, row, (*keys, "key"), int)
            else:
                _get(saved, row, (*keys, "schema"), str)
                _get(saved, row, (*keys, "lifted"), int)
            for key in ("counts", "snapshot"):
                counts = _numbers(saved, _get(saved, row, (*keys, key), list), (*keys, key),
                                  int, width)
                if any(c < 0 for c in counts):
                    raise saved.error((*keys, key), "a count below 0")
    if "rewards" in learners:
        keys = ("learners", "rewards")
        rewards = _get(saved, learners, keys, dict)
        names = _numbers(saved, _get(saved, rewards, (*keys, "features"), list),
                         (*keys, "features"), str)
        n = len(names)
        _get(saved, rewards, (*keys, "ridge"), float)
        _get(saved, rewards, (*keys, "observations"), int)
        for key in ("gram", "covariance", "inverse"):
            for row in _numbers(saved, _get(saved, rewards, (*keys, key), list), (*keys, key),
                                list, n):
                _numbers(saved, row, (*keys, key), float, n)
        for key in ("target", "weights"):
            _numbers(saved, _get(saved, rewards, (*keys, key), list), (*keys, key), float, n)


def _check_precondition(saved: SavedLearners, keys: tuple[str | int, ...], state: Any) -> None:
    _need(saved, keys, state, dict)
    kind = _get(saved, state, (*keys, "kind"), str)
    if kind == "mbp":
        _numbers(saved, _get(saved, state, (*keys, "hypothesis"), list), (*keys, "hypothesis"),
                 int)
    elif kind == "kwik":
        _get(saved, state, (*keys, "size"), int)
        _get(saved, state, (*keys, "never_alive"), bool)
        live = _numbers(saved, _get(saved, state, (*keys, "live"), list), (*keys, "live"), int)
        if any(not 0 <= v < 1 << 64 for v in live):
            raise saved.error((*keys, "live"), "a hypothesis mask outside 64 bits")
        for pair in _get(saved, state, (*keys, "failures"), list):
            _numbers(saved, pair, (*keys, "failures"), int, 2)
        _numbers(saved, _get(saved, state, (*keys, "positive"), list), (*keys, "positive"), int)
    elif kind == "kwik-mb":
        _numbers(saved, _get(saved, state, (*keys, "state"), list), (*keys, "state"), int)
        for pair in _get(saved, state, (*keys, "pairs"), list):
            _numbers(saved, pair, (*keys, "pairs"), int, 2)
        for pair in _get(saved, state, (*keys, "failures"), list):
            _need(saved, (*keys, "failures"), pair, list)
            if len(pair) != 2 or not isinstance(pair[0], str) or not isinstance(pair[1], int):
                raise saved.error((*keys, "failures"), "expected [input, count] pairs")
        _numbers(saved, _get(saved, state, (*keys, "positive"), list), (*keys, "positive"), str)
    else:
        raise saved.error((*keys, "kind"), f"unknown precondition learner '{kind}'")


# ---------------------------------------------------------------------- into an agent
def load_into(agent: Agent, saved: SavedLearners) -> None:
    """Give a fresh agent the saved learners. Refused (:class:`ProtocolError`, naming the file
    and the first difference) for another domain, changed schemas, other learners or another
    sample size; the counts K, M, P stay the agent's own (they restart)."""
    data = saved.data
    difference = _signature_difference(data["domain"], domain_signature(agent))
    if difference is None:
        mine = _settings(agent)
        for key, value in data["settings"].items():
            if key in mine and value != mine[key]:
                difference = (f"their {key} {_shown(value)} is not this agent's "
                              f"{_shown(mine[key])}")
                break
    if difference is not None:
        raise ProtocolError(f"{saved.path}: cannot start from these saved learners: "
                            f"{difference}")
    learners = data["learners"]
    for name, state in learners["preconditions"].items():
        if name not in agent.precondition_learners:
            raise saved.error(("learners", "preconditions", name),
                              f"a precondition learner for '{name}', where the agent learns "
                              "no precondition of it")
        _load_precondition(saved, agent.precondition_learners[name], state,
                           ("learners", "preconditions", name))
    if agent.outcome_learner is not None:
        _load_outcomes(agent, saved, learners)
    if agent.reward_learner is not None:
        _load_rewards(agent, saved, learners)
    agent.learned_on = list(data["learned_on"])
    for name in agent.schemas:
        agent._predict_preconditions(name)
    agent._dirty = True


def _shown(value: Any) -> str:
    return "none" if value is None else f"'{value}'" if isinstance(value, str) else str(value)


def _load_precondition(saved: SavedLearners, learner: PreconditionLearner,
                       state: dict[str, Any], keys: tuple[str, ...]) -> None:
    width = len(learner.literal_names)
    if state["kind"] != learner.kind:
        raise saved.error((*keys, "kind"), f"a '{state['kind']}' precondition learner, where "
                                           f"the agent has a '{learner.kind}' one")
    if isinstance(learner, MBPConjunction):
        hypothesis = _numbers(saved, state["hypothesis"], (*keys, "hypothesis"), int, width)
        learner.hypothesis = np.array(hypothesis, dtype=bool)
    elif isinstance(learner, KWIKConjunction):
        if state["size"] != learner.size:
            raise ProtocolError(f"{saved.path}: cannot start from these saved learners: "
                                f"schema '{learner.schema}': KWIK conjunctions of at most "
                                f"{state['size']} literals in the file, {learner.size} here")
        learner.live = np.array(state["live"], dtype=np.uint64)
        learner.never_alive = bool(state["never_alive"])
        learner.failures = {int(k): int(n) for k, n in state["failures"]}
        learner.positive = {int(k) for k in state["positive"]}
    elif isinstance(learner, KWIKMBDisjunction):
        variables = _numbers(saved, state["state"], (*keys, "state"), int, learner.n)
        learner.state = np.array(variables, dtype=np.int8)
        learner.pairs = [(int(a), int(b)) for a, b in state["pairs"]]
        try:
            learner.failures = {bytes.fromhex(k): int(n) for k, n in state["failures"]}
            learner.positive = {bytes.fromhex(k) for k in state["positive"]}
        except ValueError:
            raise saved.error((*keys, "failures"), "an input that is not hex") from None


def _load_outcomes(agent: Agent, saved: SavedLearners, learners: dict[str, Any]) -> None:
    env, outcome = agent.env, agent.outcome_learner
    assert outcome is not None
    rows = learners.get("outcomes")
    if rows is None:
        raise saved.error(("learners",), "missing \"outcomes\"")
    tabular = agent.settings.granularity == "tabular"
    if tabular:
        mine = {"problem": env.problem.name, "states": len(env.states),
                "actions": env.n_actions}
        if learners.get("tabular_problem") != mine:
            raise ProtocolError(f"{saved.path}: cannot start from these saved learners: "
                                "tabular outcome learners are per state and ground action of "
                                f"one problem, {_tabular(learners.get('tabular_problem'))}, "
                                f"not {_tabular(mine)}")
        index: dict[Any, dict[str, Any]] = {}
        for i, row in enumerate(rows):
            if "key" not in row:
                raise saved.error(("learners", "outcomes", i), "missing \"key\"")
            index[int(row["key"])] = row
    else:
        index = {}
        for i, row in enumerate(rows):
            if "schema" not in row:
                raise saved.error(("learners", "outcomes", i), "missing \"schema\"")
            index[(row["schema"], int(row["lifted"]))] = row
    schemas = [a.name for a in env.task.domain.actions]
    for key in range(outcome.n_keys):
        ident = key if tabular else (schemas[int(env.parts.part_schema[key])],
                                     int(env.parts.lifted[key]))
        row = index.get(ident)
        if row is None:
            continue  # a part the saved problems never had active: still unknown
        width = int(outcome.n_branches[key])
        if row["branches"] != width or row["no_change"] != int(outcome.no_change[key]):
            raise ProtocolError(
                f"{saved.path}: cannot start from these saved learners: part {ident} has "
                f"{row['branches']} branches (no change: {row['no_change']}) in the file, "
                f"{width} (no change: {int(outcome.no_change[key])}) here")
        outcome.counts[key, :width] = row["counts"]
        outcome.snapshot[key, :width] = row["snapshot"]


def _tabular(info: Any) -> str:
    if not isinstance(info, dict):
        return "unknown"
    return (f"problem '{info.get('problem')}' ({info.get('states')} states, "
            f"{info.get('actions')} actions)")


def _load_rewards(agent: Agent, saved: SavedLearners, learners: dict[str, Any]) -> None:
    learner = agent.reward_learner
    assert learner is not None
    rewards = learners.get("rewards")
    if rewards is None:
        raise saved.error(("learners",), "missing \"rewards\"")
    names = list(agent.env.reward_names)
    theirs = list(rewards["features"])
    missing = [n for n in theirs if n not in names]
    if missing:
        raise ProtocolError(f"{saved.path}: cannot start from these saved learners: the reward "
                            f"feature '{missing[0]}' is learned in the file but this problem "
                            "has none")
    learner.observations = int(rewards["observations"])
    if theirs == names and math.isclose(rewards["ridge"], learner.ridge, rel_tol=0, abs_tol=0):
        # the same features and regulariser: restore the answers exactly
        learner.covariance = np.array(rewards["covariance"], dtype=np.float64)
        learner.target = np.array(rewards["target"], dtype=np.float64)
        learner.weights = np.array(rewards["weights"], dtype=np.float64)
        learner._inverse = np.array(rewards["inverse"], dtype=np.float64)
        return
    # features this problem adds were 0 in every saved observation: their sums are 0
    where = np.array([names.index(n) for n in theirs], dtype=np.int64)
    n = len(names)
    gram = np.zeros((n, n))
    gram[np.ix_(where, where)] = np.array(rewards["gram"], dtype=np.float64)
    target = np.zeros(n)
    target[where] = rewards["target"]
    learner.target = target
    if isinstance(learner, KWIKLinearRegression):
        learner.covariance = learner.ridge * np.eye(n) + gram
        learner._inverse = np.asarray(np.linalg.inv(learner.covariance), dtype=np.float64)
        learner.weights = learner._inverse @ target
    else:
        learner.covariance = gram
        learner.weights = np.linalg.pinv(gram, hermitian=True) @ target


def describe(saved: SavedLearners) -> Iterator[str]:
    """One line per problem the learners saw."""
    for entry in saved.learned_on:
        yield f"{entry['problem']} ({entry['observed_steps']:,} observed steps)"
