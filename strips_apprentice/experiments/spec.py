"""Experiment files: what to run, written in TOML and checked against the library's registries.

An experiment is one domain, one or more problems, a teacher, a protocol, the agents with their
settings, the episodes per trial, the trials per agent and problem, a base seed, and what is
hidden from the agents::

    name = "blocksworld-p4"          # optional: "<domain>-<file stem>"
    study = "figure2"                # optional: experiments run and plotted together
    domain = "blocksworld"           # a shipped domain, or a path relative to this file
    problems = ["p4"]
    teacher = "half-unreliable"      # optional: the domain's only teacher, else "optimal"
    hidden = ["preconditions", "probabilities"]   # optional (any of agent.HIDDEN)
    episodes = 30
    trials = 30
    seed = 0
    gamma = 1.0                      # optional: the problem's, else 1
    horizon = 100                    # optional: the problem's, else 100; "inf" with gamma < 1

    [protocol]                       # any field of ProtocolSettings
    protocol = "value"
    epsilon = 1.0
    k = 2

    [environment]                    # optional: other keyword arguments of LearningEnvironment
    rmax = 0.0

    [agents.kwik]                    # one table per agent: its label
    [agents.mbp]
    [agents.kwik-mbp-variant]
    preset = "kwik-mbp"              # an entry of agent.AGENTS (default: the label)
    episodes = 50                    # optional: this agent's episodes
    samples = 20                     # any other key: a field of AgentSettings

    [agents.kwik-mbp-from-p4]        # learn small, act big (saved learners, issue 18):
    preset = "kwik-mbp"
    pretrain_problem = "p4"          # each trial first learns on this problem of the domain
    pretrain_episodes = 30           # for this many episodes (same teacher and protocol),
                                     # then starts on the experiment's problem from its learners
    # load_learners = "p4.json"      # or: every trial starts from this saved learners file

Keys are checked against the dataclass fields and constructor parameters of the library (so a
setting added there is accepted here without a change), values against their type hints, and
names against the registries; every error names the file, the line and the key, with a "did
you mean" where a close name exists. Relative paths are read from the file's folder.
"""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import json
import math
import re
import tomllib
import types
import typing
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from strips_apprentice.agent import (
    AGENTS,
    HIDDEN,
    AgentSettings,
    LearningEnvironment,
    ProtocolSettings,
)
from strips_apprentice.errors import (
    ExperimentError,
    InputFileError,
    SourceLocation,
    StripsApprenticeError,
)
from strips_apprentice.files import display_path
from strips_apprentice.language import load, load_teacher
from strips_apprentice.language.suggest import suggest
from strips_apprentice.resources import domains_dir

# the keys of LearningEnvironment that the file sets elsewhere (top level, or from the problem)
_ENVIRONMENT_FIXED = ("self", "domain", "problem", "gamma", "horizon", "hidden")
_TOP = {
    "name": str, "study": str, "description": str, "domain": str, "problems": list,
    "teacher": str, "hidden": list, "episodes": int, "trials": int, "seed": int,
    "gamma": float, "horizon": (int, str), "protocol": dict, "environment": dict,
    "agents": dict,
}
_REQUIRED = ("domain", "problems", "episodes", "trials", "agents")
_AGENT_OWN = ("preset", "episodes")
_TRANSFER = {"load_learners": str, "pretrain_problem": str, "pretrain_episodes": int}
"""An agent's keys for starting from saved learners (:mod:`strips_apprentice.agent.saved`)."""


@dataclass(frozen=True)
class AgentSpec:
    """One agent of an experiment: a label, a preset of :data:`AGENTS` and field overrides."""

    label: str
    preset: str
    episodes: int
    overrides: tuple[tuple[str, Any], ...] = ()
    transfer: tuple[tuple[str, Any], ...] = ()
    """Where its learners start from: ``load_learners`` (a learners file, resolved), or
    ``pretrain_problem`` (resolved) and ``pretrain_episodes``; empty: from nothing."""

    def settings(self) -> AgentSettings:
        return dataclasses.replace(AgentSettings.preset(self.preset), **dict(self.overrides))

    @property
    def start(self) -> dict[str, Any]:
        return dict(self.transfer)


@dataclass(frozen=True)
class TrialKey:
    """Which trial: its experiment, agent label, problem and index (0-based)."""

    experiment: str
    agent: str
    problem: str
    trial: int


@dataclass(frozen=True)
class Experiment:
    """A checked experiment file. ``domain``, ``problems`` and ``teacher`` are as ``load`` takes
    them (shipped names or absolute paths); ``problem_ids`` name the problems in results."""

    name: str
    path: str
    text: str
    domain: str
    problems: tuple[str, ...]
    problem_ids: tuple[str, ...]
    episodes: int
    trials: int
    seed: int
    agents: tuple[AgentSpec, ...]
    protocol: tuple[tuple[str, Any], ...] = ()
    environment: tuple[tuple[str, Any], ...] = ()
    hidden: tuple[str, ...] | None = None
    teacher: str | None = None
    gamma: float | None = None
    horizon: float | None = None
    study: str | None = None
    description: str = ""

    def protocol_settings(self) -> ProtocolSettings:
        return ProtocolSettings(**dict(self.protocol))

    def agent(self, label: str) -> AgentSpec:
        return next(a for a in self.agents if a.label == label)

    def problem(self, problem_id: str) -> str:
        return self.problems[self.problem_ids.index(problem_id)]

    def with_trials(self, trials: int) -> Experiment:
        return dataclasses.replace(self, trials=trials)

    def trial_keys(self) -> Iterator[TrialKey]:
        """Every trial, trial-major, so that a run cut short has results of every agent."""
        for trial in range(self.trials):
            for problem in self.problem_ids:
                for agent in self.agents:
                    yield TrialKey(self.name, agent.label, problem, trial)

    def seed_sequence(self, key: TrialKey) -> np.random.SeedSequence:
        """The trial's seed: from the base seed, the agent's label, the problem and the trial
        index, whatever worker runs it and however many there are."""
        return np.random.SeedSequence(
            [self.seed, name_key(key.agent), name_key(key.problem), key.trial])

    def canonical(self) -> dict[str, Any]:
        """What the results depend on (not the trial count, which a run may extend): compared
        with what a results database holds before resuming into it."""
        out = dataclasses.asdict(self)
        for key in ("path", "text", "trials", "description"):
            out.pop(key)
        for agent in out["agents"]:  # as before transfer existed, for databases of then
            if not agent["transfer"]:
                agent.pop("transfer")
        return json.loads(json.dumps(out, default=str))


def name_key(name: str) -> int:
    """A stable 64-bit integer for a name (Python's hash() changes from run to run)."""
    return int.from_bytes(hashlib.sha256(name.encode("utf-8")).digest()[:8], "little")


# ---------------------------------------------------------------------- loading
def load_experiment(path: str | Path) -> Experiment:
    """Read and check one experiment file."""
    path = Path(path)
    shown = display_path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputFileError(f"{shown}: no such experiment file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise InputFileError(f"{shown}: cannot read: {error}") from None
    return parse_experiment(text, shown, path.resolve().parent)


def parse_experiment(text: str, path: str, folder: Path) -> Experiment:
    """Check an experiment file's text; ``folder`` anchors its relative paths."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise _syntax_error(error, text, path) from None
    return _Checker(text, path, folder).experiment(data)


def _syntax_error(error: tomllib.TOMLDecodeError, text: str, path: str) -> ExperimentError:
    message = str(error)
    lines = text.splitlines()
    if message.startswith("Unclosed array"):
        opened = _unclosed_bracket(text, message)
        if opened is not None:
            line, column = opened
            return ExperimentError("unclosed array: no ']' closes this '['",
                                   SourceLocation(path, line, column, lines[line - 1]))
    where = re.search(r"\(at line (\d+), column (\d+)\)$", message)
    if where is None:
        return ExperimentError(f"{path}: {message}")
    line, column = int(where.group(1)), int(where.group(2))
    source = lines[line - 1] if 0 < line <= len(lines) else ""
    return ExperimentError(message[:where.start()].strip(),
                           SourceLocation(path, line, column, source))


_TOML_SKIPPED = re.compile(r'"""[\s\S]*?"""'  # what holds no bracket: strings, comments
                           r"|'''[\s\S]*?'''"
                           r'|"(?:[^"\\\n]|\\.)*"'
                           r"|'[^'\n]*'"
                           r"|#[^\n]*")


def _unclosed_bracket(text: str, message: str) -> tuple[int, int] | None:
    """(line, column) of the innermost '[' still open where tomllib stopped (strings and
    comments skipped; table headers close on their own line)."""
    where = re.search(r"\(at line (\d+), column (\d+)\)$", message)
    end = len(text)
    if where is not None:
        line, column = int(where.group(1)), int(where.group(2))
        starts = [0] + [m.end() for m in re.finditer("\n", text)]
        end = starts[line - 1] + column - 1 if line <= len(starts) else len(text)
    code = _TOML_SKIPPED.sub(lambda m: " " * len(m.group()), text[:end])
    opened: list[int] = []
    for match in re.finditer(r"[\[\]]", code):
        if match.group() == "[":
            opened.append(match.start())
        elif opened:
            opened.pop()
    if not opened:
        return None
    start = opened[-1]
    line_start = text.rfind("\n", 0, start) + 1
    return text.count("\n", 0, start) + 1, start - line_start + 1


class _Checker:
    def __init__(self, text: str, path: str, folder: Path) -> None:
        self.text, self.path, self.folder = text, path, folder
        self.lines = text.splitlines()
        self.places = _key_places(self.lines)

    # -------------------------------------------------------------- errors
    def error(self, key: str, message: str) -> ExperimentError:
        """An error at ``key`` (dotted): located at its line where the file has one."""
        place = self.places.get(key)
        if place is None and "." in key:  # a key given inline: the line of its table
            place = self.places.get(key.rsplit(".", 1)[0])
        if place is None:
            return ExperimentError(f"{self.path}: key '{key}': {message}")
        line, column = place
        return ExperimentError(f"key '{key}': {message}",
                               SourceLocation(self.path, line, column, self.lines[line - 1],
                                              width=len(key.rsplit(".", 1)[-1])))

    def error_at(self, key: str, value: str, message: str) -> ExperimentError:
        """An error at the string ``value`` of ``key`` (an entry of an array that may span
        lines), else at the key."""
        place = self.places.get(key)
        if place is not None:
            quoted = re.compile(rf"([\"']){re.escape(value)}\1")
            for number in range(place[0], len(self.lines) + 1):
                found = quoted.search(self.lines[number - 1],
                                      place[1] - 1 if number == place[0] else 0)
                if found:
                    return ExperimentError(message, SourceLocation(
                        self.path, number, found.start() + 1, self.lines[number - 1],
                        width=len(found.group())))
        return self.error(key, message)

    def unknown(self, key: str, known: typing.Iterable[str], what: str) -> ExperimentError:
        name = key.rsplit(".", 1)[-1]
        known = list(known)
        return self.error(key, f"unknown {what} '{name}'{suggest(name, known)} "
                               f"(known: {', '.join(known)})")

    # -------------------------------------------------------------- the file
    def experiment(self, data: dict[str, Any]) -> Experiment:
        for key, value in data.items():
            if key not in _TOP:
                raise self.unknown(key, _TOP, "key")
            kinds = _TOP[key]
            self.expect(key, value, kinds if isinstance(kinds, tuple) else (kinds,))
        for key in _REQUIRED:
            if key not in data:
                raise ExperimentError(f"{self.path}: the key '{key}' is missing")
        episodes = self.positive("episodes", data["episodes"])
        trials = self.positive("trials", data["trials"])
        seed = data.get("seed", 0)
        if seed < 0:
            raise self.error("seed", f"the seed must be >= 0, not {seed}")
        domain = self.resolve(data["domain"])
        problems = data["problems"]
        if not problems:
            raise self.error("problems", "name at least one problem")
        loaded_problems = []
        for i, problem in enumerate(problems):
            self.expect(f"problems[{i}]", problem, (str,), place="problems")
            loaded_problems.append(self.resolve(problem))
        ids = tuple(Path(p).stem for p in problems)
        if len(set(ids)) < len(ids):
            raise self.error("problems", "two problems have the same name")
        hidden = None
        if "hidden" in data:
            for h in data["hidden"]:
                if h not in HIDDEN:
                    raise self.error("hidden", f"cannot hide '{h}'{suggest(str(h), HIDDEN)} "
                                               f"(hidden parts are {', '.join(HIDDEN)})")
            hidden = tuple(data["hidden"])
        gamma = float(data["gamma"]) if "gamma" in data else None
        if gamma is not None and not 0 <= gamma <= 1:
            raise self.error("gamma", f"the discount must be in [0, 1], not {gamma}")
        horizon = self.horizon(data["horizon"]) if "horizon" in data else None
        protocol = self.fields("protocol", data.get("protocol", {}), ProtocolSettings)
        try:
            ProtocolSettings(**protocol)
        except StripsApprenticeError as error:
            raise self.error("protocol", error.message) from None
        environment = self.environment(data.get("environment", {}))
        agents = self.agents(data["agents"], episodes)
        teacher = data.get("teacher")
        teacher_path = None if teacher is None else self.resolve(teacher)
        domain_name = ""
        for written, problem in zip(problems, loaded_problems, strict=True):
            # the language's own located errors for the files; a name that matches no file
            # located at the name as this file writes it
            try:
                loaded = load(domain, problem)
            except InputFileError as error:
                if error.location is not None:
                    raise
                about_problem = error.message.startswith(f"{problem}:")
                raise self.error_at("problems" if about_problem else "domain",
                                    written if about_problem else data["domain"],
                                    error.message) from None
            if loaded.problem is None:
                raise self.error("problems", f"'{problem}' holds no problem")
            domain_name = loaded.domain.name
            if protocol.get("protocol", "value") != "autonomous":
                try:
                    load_teacher(teacher_path, loaded)
                except InputFileError as error:
                    raise self.error("teacher", error.message) from None
        for agent in agents:
            pretrain = agent.start.get("pretrain_problem")
            if pretrain is not None and load(domain, pretrain).problem is None:
                raise self.error(f"agents.{agent.label}.pretrain_problem",
                                 f"'{pretrain}' holds no problem")
        name = data.get("name") or f"{domain_name}-{Path(self.path).stem}"
        return Experiment(
            name=name, path=self.path, text=self.text, domain=domain,
            problems=tuple(loaded_problems), problem_ids=ids, episodes=episodes, trials=trials,
            seed=seed, agents=agents, protocol=tuple(protocol.items()),
            environment=tuple(environment.items()), hidden=hidden, teacher=teacher_path,
            gamma=gamma, horizon=horizon, study=data.get("study"),
            description=data.get("description", ""))

    def expect(self, key: str, value: Any, kinds: tuple[type, ...],
               place: str | None = None) -> None:
        ok = any(isinstance(value, kind) and not (kind in (int, float) and isinstance(
            value, bool)) for kind in kinds) or (float in kinds and isinstance(value, int)
                                                 and not isinstance(value, bool))
        if not ok:
            names = " or ".join(_TOML_NAMES.get(k, k.__name__) for k in kinds)
            raise self.error(place or key, f"expected {names}, not {_toml_kind(value)}")

    def positive(self, key: str, value: int) -> int:
        if value < 1:
            raise self.error(key, f"expected a positive number, not {value}")
        return value

    def horizon(self, value: int | str) -> float:
        if isinstance(value, str):
            if value.lower() in ("inf", "infinite", "infinity"):
                return math.inf
            raise self.error("horizon", f"expected a whole number or \"inf\", not '{value}'")
        if value < 0:
            raise self.error("horizon", f"the horizon must be >= 0, not {value}")
        return float(value)

    def resolve(self, name: str) -> str:
        """A path relative to the experiment file where one exists there, else as written (a
        shipped name, or a path relative to the working directory)."""
        candidate = self.folder / name
        return str(candidate.resolve()) if candidate.exists() else name

    def fields(self, table: str, values: Mapping[str, Any], target: Any,
               names: typing.Iterable[str] | None = None) -> dict[str, Any]:
        """``values`` checked against ``target``'s fields (or ``names``) and type hints."""
        hints = typing.get_type_hints(target)
        known = list(names) if names is not None else [f.name for f in dataclasses.fields(
            target)]
        out = {}
        for key, value in values.items():
            where = f"{table}.{key}"
            if key not in known:
                raise self.unknown(where, known, f"{getattr(target, '__name__', table)} field")
            try:
                out[key] = _coerce(value, hints.get(key, Any))
            except _Mismatch as mismatch:
                raise self.error(where, f"expected {mismatch}, not {_toml_kind(value)}") \
                    from None
        return out

    def environment(self, values: Mapping[str, Any]) -> dict[str, Any]:
        parameters = [p for p in inspect.signature(LearningEnvironment.__init__).parameters
                      if p not in _ENVIRONMENT_FIXED]
        return self.fields("environment", values, LearningEnvironment.__init__, parameters)

    def agents(self, tables: dict[str, Any], episodes: int) -> tuple[AgentSpec, ...]:
        if not tables:
            raise self.error("agents", "name at least one agent ([agents.NAME])")
        names = [f.name for f in dataclasses.fields(AgentSettings)]
        out = []
        for label, table in tables.items():
            where = f"agents.{label}"
            if not isinstance(table, dict):
                raise self.error(where, f"expected a table, not {_toml_kind(table)}")
            preset = table.get("preset", label)
            if not isinstance(preset, str) or preset not in AGENTS:
                key = f"{where}.preset" if "preset" in table else where
                raise self.error(key, f"unknown agent preset '{preset}'"
                                      f"{suggest(str(preset), AGENTS)} (known: "
                                      f"{', '.join(AGENTS)}; set 'preset' to use another label)")
            own = int(table.get("episodes", episodes))
            if "episodes" in table:
                self.expect(f"{where}.episodes", table["episodes"], (int,))
                self.positive(f"{where}.episodes", own)
            rest = {k: v for k, v in table.items() if k not in _AGENT_OWN + tuple(_TRANSFER)}
            for key in rest:
                if key not in names:
                    raise self.unknown(f"{where}.{key}", [*_AGENT_OWN, *_TRANSFER, *names],
                                       "agent setting")
            overrides = self.fields(where, rest, AgentSettings)
            transfer = self.transfer(where, table)
            spec = AgentSpec(label, preset, own, tuple(overrides.items()), transfer)
            try:
                spec.settings()
            except StripsApprenticeError as error:
                raise self.error(where, error.message) from None
            out.append(spec)
        return tuple(out)


    def transfer(self, where: str, table: dict[str, Any]) -> tuple[tuple[str, Any], ...]:
        """The agent's start from saved learners: a file, or a problem to learn on first."""
        out: dict[str, Any] = {}
        for key, kind in _TRANSFER.items():
            if key in table:
                self.expect(f"{where}.{key}", table[key], (kind,))
                out[key] = table[key]
        if "load_learners" in out and "pretrain_problem" in out:
            raise self.error(f"{where}.load_learners", "give load_learners or "
                                                       "pretrain_problem, not both")
        if ("pretrain_problem" in out) != ("pretrain_episodes" in out):
            given = "pretrain_problem" if "pretrain_problem" in out else "pretrain_episodes"
            raise self.error(f"{where}.{given}", "pretrain_problem and pretrain_episodes go "
                                                 "together")
        if "pretrain_episodes" in out:
            self.positive(f"{where}.pretrain_episodes", out["pretrain_episodes"])
        if "load_learners" in out:
            candidate = self.folder / out["load_learners"]
            if not candidate.is_file():
                raise self.error(f"{where}.load_learners",
                                 f"no learners file '{out['load_learners']}' beside this file")
            out["load_learners"] = str(candidate.resolve())
        if "pretrain_problem" in out:
            out["pretrain_problem"] = self.resolve(out["pretrain_problem"])
        return tuple(out.items())


class _Mismatch(Exception):
    pass


_TOML_NAMES = {int: "an integer", float: "a number", str: "a string", bool: "true or false",
               list: "an array", dict: "a table"}


def _toml_kind(value: Any) -> str:
    for kind in (bool, int, float, str, list, dict):
        if isinstance(value, kind):
            return "a boolean" if kind is bool else _TOML_NAMES[kind]
    return type(value).__name__


def _coerce(value: Any, hint: Any) -> Any:
    """``value`` (from TOML) as the type ``hint`` asks for, or :class:`_Mismatch`."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in args if a is not type(None)]
        for option in options:
            try:
                return _coerce(value, option)
            except _Mismatch:
                continue
        raise _Mismatch(" or ".join(_hint_name(o) for o in options))
    if hint is bool:
        if isinstance(value, bool):
            return value
    elif hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif hint is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
    elif hint is str:
        if isinstance(value, str):
            return value
    elif origin is tuple:
        if isinstance(value, list):
            return tuple(_coerce(v, args[0]) for v in value)
    else:  # a type this reader does not know: the constructor checks it
        return value
    raise _Mismatch(_hint_name(hint))


def _hint_name(hint: Any) -> str:
    if typing.get_origin(hint) is tuple:
        return "an array"
    return _TOML_NAMES.get(hint, getattr(hint, "__name__", str(hint)))


_HEADER = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r"^\s*(\"[^\"]*\"|'[^']*'|[A-Za-z0-9_\-]+)\s*=")


def _key_places(lines: list[str]) -> dict[str, tuple[int, int]]:
    """Dotted key -> (line, column) of its first definition (tables at their header)."""
    places: dict[str, tuple[int, int]] = {}
    table = ""
    for number, line in enumerate(lines, 1):
        header = _HEADER.match(line)
        if header:
            parts = [part.strip().strip("\"'") for part in _split_dotted(header.group(1))]
            table = ".".join(parts)
            places.setdefault(table, (number, line.rindex(parts[-1]) + 1))  # at its last part
            continue
        key = _KEY.match(line)
        if key:
            name = key.group(1).strip("\"'")
            places.setdefault(f"{table}.{name}" if table else name,
                              (number, line.index(key.group(1)) + 1))
    return places


def _split_dotted(text: str) -> list[str]:
    return re.findall(r"\"[^\"]*\"|'[^']*'|[^.]+", text)


# ---------------------------------------------------------------------- shipped experiments
def shipped_experiments() -> list[Path]:
    """Every ``domains/*/experiments/*.toml``."""
    return sorted(domains_dir().glob("*/experiments/*.toml"))


def study_files(study: str) -> list[Path]:
    """The shipped experiment files that belong to ``study`` (their ``study`` key)."""
    out = []
    for path in shipped_experiments():
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except (OSError, tomllib.TOMLDecodeError):
            continue  # reported when the file itself is loaded
        if data.get("study") == study:
            out.append(path)
    return out


def shipped_studies() -> list[str]:
    names = set()
    for path in shipped_experiments():
        try:
            study = tomllib.loads(path.read_text(encoding="utf-8")).get("study")
        except (OSError, tomllib.TOMLDecodeError):
            continue
        if isinstance(study, str):
            names.add(study)
    return sorted(names)
