"""Running experiments: every trial on any ``concurrent.futures``-style executor.

A trial is a pure function of its experiment and :class:`~.spec.TrialKey` (:func:`run_trial`):
it builds (or reuses, per worker process) the learning environment and the teacher, draws
everything from a Generator seeded by the trial's own SeedSequence, and returns its rows. Only
the calling process writes to the database, one transaction per finished trial, so results do
not depend on which worker ran what, on how many there were, or on the executor (a process
pool, a Dask cluster through ``Client.get_executor()``, or any object with ``submit``
returning a ``concurrent.futures.Future``). Trials already in the database are skipped.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import json
import math
import os
import signal
import sys
import threading
import time
from collections import OrderedDict
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from strips_apprentice.agent import (
    Agent,
    EpisodeRecord,
    LearningEnvironment,
    Teacher,
    learning_environment,
    resolved_for,
    run,
    run_teacher,
)
from strips_apprentice.agent.saved import learners_data, parse_learners
from strips_apprentice.errors import ExperimentError
from strips_apprentice.experiments.cases import theorem_case
from strips_apprentice.experiments.spec import Experiment, TrialKey, name_key
from strips_apprentice.experiments.store import ResultStore
from strips_apprentice.grounding.budget import DEFAULT_SHARE, default_max_memory
from strips_apprentice.language import load
from strips_apprentice.progress import progress_bar

_WORLDS: OrderedDict[tuple[Any, ...], tuple[LearningEnvironment, Teacher | None]] = \
    OrderedDict()
_WORLDS_KEPT = 4  # environments kept per worker process


def _world(experiment: Experiment, problem_id: str
           ) -> tuple[LearningEnvironment, Teacher | None]:
    """The environment and teacher of a problem, built once per worker process."""
    return _world_of(experiment, experiment.problem(problem_id))


def _world_of(experiment: Experiment, problem: str
              ) -> tuple[LearningEnvironment, Teacher | None]:
    """The same for a problem given as ``load`` takes it (an agent's pretraining problem)."""
    autonomous = experiment.protocol_settings().protocol == "autonomous"
    key = (experiment.domain, problem, experiment.hidden,
           experiment.gamma, experiment.horizon, experiment.environment, experiment.teacher,
           autonomous)
    if key in _WORLDS:
        _WORLDS.move_to_end(key)
        return _WORLDS[key]
    loaded = load(experiment.domain, problem)
    extra: dict[str, Any] = dict(experiment.environment)
    extra.setdefault("max_memory", worker_memory_budget())
    if experiment.hidden is not None:
        extra["hidden"] = experiment.hidden
    env = learning_environment(loaded, experiment.gamma, experiment.horizon, **extra)
    teacher = run_teacher(env, loaded, experiment.protocol_settings(), experiment.teacher)
    _WORLDS[key] = (env, teacher)
    while len(_WORLDS) > _WORLDS_KEPT:
        _WORLDS.popitem(last=False)
    return env, teacher


_POOL_BUDGET: int | None = None
"""The memory budget a process pool's parent gave each of its workers (None outside one)."""


def worker_memory_budget() -> int | None:
    """The reachable MDP's memory budget in this process, so that workers side by side do not
    each take the default share of the same memory: in a :func:`process_pool` worker, that
    share of the available memory divided by the number of workers; in a Dask worker, the
    share of its own memory limit (a local cluster divides the machine's memory among its
    workers); elsewhere None (the default share, for the one process)."""
    if _POOL_BUDGET is not None:
        return _POOL_BUDGET
    distributed = sys.modules.get("distributed")  # a Dask worker has imported it already
    if distributed is None:
        return None
    try:
        worker = distributed.get_worker()
    except ValueError:  # not in a worker
        return None
    limit = getattr(getattr(worker, "memory_manager", None), "memory_limit", None)
    return int(limit * DEFAULT_SHARE) if limit else None


@dataclass(frozen=True)
class TrialResult:
    """A finished trial: its row of ``trials`` and its rows of ``episodes``."""

    key: TrialKey
    trial: dict[str, Any]
    episodes: tuple[dict[str, Any], ...]

    def __repr__(self) -> str:  # one line, not every episode's row
        k = self.key
        return (f"TrialResult({k.experiment} {k.problem} {k.agent} trial {k.trial}: "
                f"{len(self.episodes)} episodes, {self.trial['seconds']:.2f} s)")


def run_trial(experiment: Experiment, key: TrialKey, version: str) -> TrialResult:
    """Run one trial (in whatever process the executor chose)."""
    start, cpu = time.perf_counter(), time.process_time()
    env, teacher = _world(experiment, key.problem)
    spec = experiment.agent(key.agent)
    settings = spec.settings()
    agent = Agent(env, settings)
    learners_from = _start_learners(experiment, key, agent)
    v_t = teacher.value() if teacher is not None else None
    # epsilon a number, an "auto" observation phase Remark 1's m (recorded in the info)
    protocol = resolved_for(agent, experiment.protocol_settings(), spec.episodes, v_t)
    seed = experiment.seed_sequence(key)
    rng = np.random.default_rng(seed)
    seconds: list[float] = []
    last = [time.perf_counter()]

    def tick(record: EpisodeRecord) -> None:
        now = time.perf_counter()
        seconds.append(now - last[0])
        last[0] = now

    records = run(agent, teacher, protocol, spec.episodes, rng, tick, evaluate_agent=True)
    names = {"experiment": key.experiment, "agent": key.agent, "problem": key.problem,
             "trial": key.trial}
    episodes = tuple(
        names | episode_row(record, protocol.tolerance, protocol.k) | {"seconds": s}
        for record, s in zip(records, seconds, strict=True))
    info = {
        "settings": dataclasses.asdict(settings), "samples": agent.samples,
        "teacher": teacher.spec.name if teacher is not None else None,
        "teacher_value": teacher.value() if teacher is not None else None,
        "states": len(env.states), "ground_actions": env.n_actions, "gamma": env.gamma,
        "horizon": None if math.isinf(env.horizon) else env.horizon,
        "hidden": list(env.hidden), "protocol": dataclasses.asdict(protocol),
        "observed_steps": agent.counts.steps,
        "ambiguous": {"outcomes": agent.counts.ambiguous_outcomes,
                      "rewards": agent.counts.ambiguous_rewards},
        "cpu_seconds": time.process_time() - cpu, "learners_from": learners_from}
    trial = names | {"seed": f"{seed.entropy} {list(seed.spawn_key)}",
                     "seconds": time.perf_counter() - start, "version": version,
                     "info": info}
    return TrialResult(key, trial, episodes)


def _start_learners(experiment: Experiment, key: TrialKey, agent: Agent
                    ) -> dict[str, Any] | None:
    """Give the trial's agent the learners its spec starts from: a saved file, or what an
    agent with its settings learns first on its pretraining problem (the same for every
    problem of the experiment: seeded by the agent, that problem and the trial), carried
    over in the saved form. Returns what the trial's info says about it (None: nothing)."""
    start = experiment.agent(key.agent).start
    if "load_learners" in start:
        saved = agent.load_learners(start["load_learners"])
        return {"file": start["load_learners"], "learned_on": saved.learned_on}
    if "pretrain_problem" not in start:
        return None
    env, teacher = _world_of(experiment, start["pretrain_problem"])
    first = Agent(env, agent.settings)
    seed = np.random.SeedSequence([experiment.seed, name_key(key.agent),
                                   name_key(f"pretrain {start['pretrain_problem']}"),
                                   key.trial])
    # resolved by run() on the pretraining problem, as a trial's is on its own (V_T included)
    run(first, teacher, experiment.protocol_settings(), start["pretrain_episodes"],
        np.random.default_rng(seed))
    saved = parse_learners(json.dumps(learners_data(first)), f"{key.agent} pretrained")
    agent.load_learners(saved)
    return {"pretrain_problem": start["pretrain_problem"],
            "pretrain_episodes": start["pretrain_episodes"], "learned_on": saved.learned_on}


def episode_row(record: EpisodeRecord, epsilon: float, k: float) -> dict[str, Any]:
    """A record as a row of ``episodes`` (without the names and the seconds)."""
    row = record.as_json()
    row["trace"] = int(record.trace)
    row["undervalued"] = int(record.undervalued)
    row["theorem_case"] = theorem_case(record.expected_utility, record.agent_value,
                                       record.teacher_value, record.trace, epsilon, k)
    return row


# ---------------------------------------------------------------------- running
@dataclass(frozen=True)
class RunSummary:
    total: int
    skipped: int
    ran: int
    seconds: float


def pending_trials(experiments: Sequence[Experiment], store: ResultStore) -> list[
        tuple[Experiment, TrialKey]]:
    """Trials not yet in the database, trial-major across the experiments (the first trials
    of every agent come first)."""
    out = []
    for index, experiment in enumerate(experiments):
        done = store.finished(experiment.name)
        for key in experiment.trial_keys():
            if (key.agent, key.problem, key.trial) not in done:
                out.append((key.trial, index, experiment, key))
    out.sort(key=lambda item: (item[0], item[1]))
    return [(experiment, key) for _, _, experiment, key in out]


def run_experiments(experiments: Sequence[Experiment], store: ResultStore,
                    executor: cf.Executor, show_progress: bool | None = None) -> RunSummary:
    """Run every trial not yet in ``store`` on ``executor``, writing each as it finishes.

    On an error in a trial or an interrupt, the trials not started are cancelled and the
    finished ones stay in the database (run again to resume)."""
    from strips_apprentice import __version__

    names = [e.name for e in experiments]
    if len(set(names)) < len(names):
        twice = next(n for n in names if names.count(n) > 1)
        raise ExperimentError(f"two experiments are named '{twice}': give one a 'name'")
    for experiment in experiments:
        store.register(experiment, __version__)
    total = sum(e.trials * len(e.agents) * len(e.problems) for e in experiments)
    pending = pending_trials(experiments, store)
    start = time.perf_counter()
    futures: dict[cf.Future[TrialResult], TrialKey] = {}
    with progress_bar(len(pending), "trial", "trials", show_progress) as bar:
        try:
            for experiment, key in pending:
                futures[executor.submit(run_trial, experiment, key, __version__)] = key
            for future in cf.as_completed(futures):
                result = future.result()
                store.write_trial(result.trial, result.episodes)
                bar.set_postfix_str(f"{result.key.experiment} {result.key.agent}",
                                    refresh=False)
                bar.update(1)
        finally:
            for future in futures:
                future.cancel()
    return RunSummary(total, total - len(pending), len(pending), time.perf_counter() - start)


# ---------------------------------------------------------------------- executors
def _start_worker(parent: int, budget: int) -> None:
    global _POOL_BUDGET
    _POOL_BUDGET = budget
    # Ctrl-C reaches the whole process group: only the parent, which owns the database,
    # handles it; the workers are shut down by it
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:  # a parent killed outright (SIGKILL) cannot shut its pool down
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _quiet_broken_pool() -> None:
    """Python 3.11's pool manager, finding its workers terminated, sets an exception on every
    pending future, cancelled ones included, and dies printing an InvalidStateError traceback
    (fixed in later versions). That thread's InvalidStateError is expected here: keep it off
    stderr; any other thread exception is reported as usual."""
    previous = threading.excepthook
    manager = getattr(cf.process, "_ExecutorManagerThread", ())

    def hook(args: threading.ExceptHookArgs) -> None:
        if not (isinstance(args.thread, manager) and args.exc_type is cf.InvalidStateError):
            previous(args)

    threading.excepthook = hook


@contextlib.contextmanager
def process_pool(workers: int | None = None) -> Iterator[cf.Executor]:
    """A process pool of ``workers`` processes (default: every core), each with its part of
    the default memory budget (:func:`worker_memory_budget`)."""
    workers = workers or os.cpu_count() or 1
    pool = cf.ProcessPoolExecutor(max_workers=workers, initializer=_start_worker,
                                  initargs=(os.getpid(), default_max_memory() // workers))
    try:
        yield pool
    except BaseException:
        processes = list((getattr(pool, "_processes", None) or {}).values())
        _quiet_broken_pool()
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()  # in-flight trials are lost anyway: do not wait for them
        raise
    else:
        pool.shutdown(wait=True)


@contextlib.contextmanager
def dask_executor(scheduler: str | None = None, local_workers: int | None = None
                  ) -> Iterator[cf.Executor]:
    """A ``concurrent.futures`` executor on a Dask distributed cluster: a running one at
    ``scheduler``, or a local cluster of ``local_workers`` single-threaded worker processes.
    The workers must be able to import strips_apprentice."""
    try:
        import logging

        from distributed import Client, LocalCluster
    except ImportError:
        raise ExperimentError("Dask needs the packages dask and distributed: "
                              "pip install 'strips_apprentice[dask]'") from None
    with contextlib.ExitStack() as stack:
        if scheduler is not None:
            try:
                client = stack.enter_context(Client(scheduler, timeout="20s"))
            except OSError as error:
                raise ExperimentError(f"cannot reach the Dask scheduler at {scheduler}: "
                                      f"{error}") from None
        else:
            cluster = stack.enter_context(LocalCluster(
                n_workers=local_workers or 1, threads_per_worker=1, processes=True,
                dashboard_address=None, silence_logs=logging.ERROR))
            client = stack.enter_context(Client(cluster))
        yield client.get_executor(pure=False)
