"""Experiments: TOML files of seeded trials, run on any executor, stored in SQLite, plotted.

:func:`load_experiment` reads and checks a file (:mod:`.spec`); :func:`run_experiments` runs its
trials on a ``concurrent.futures`` executor (:func:`process_pool`, :func:`dask_executor`) into a
:class:`ResultStore` (:mod:`.store`); :func:`plot_results` draws the Figure 2 plot matrix of
any stored study (:mod:`.plot`, needs matplotlib); :func:`summarize` sums each agent's trials up
(:mod:`.summary`, printed by :func:`format_summary`); :mod:`.cases` sorts episodes into the
cases of the proof of Theorem 2.
"""

from strips_apprentice.experiments.cases import CASES, theorem_case, theorem_violations
from strips_apprentice.experiments.plot import plot_results
from strips_apprentice.experiments.runner import (
    RunSummary,
    dask_executor,
    process_pool,
    run_experiments,
    run_trial,
)
from strips_apprentice.experiments.spec import (
    AgentSpec,
    Experiment,
    TrialKey,
    load_experiment,
    parse_experiment,
    shipped_experiments,
    shipped_studies,
    study_files,
)
from strips_apprentice.experiments.store import DATABASE, EPISODE_COLUMNS, ResultStore
from strips_apprentice.experiments.summary import AgentSummary, format_summary, summarize

__all__ = ["CASES", "DATABASE", "EPISODE_COLUMNS", "AgentSpec", "AgentSummary", "Experiment",
           "ResultStore", "RunSummary", "TrialKey", "dask_executor", "format_summary",
           "load_experiment", "parse_experiment", "plot_results", "process_pool",
           "run_experiments", "run_trial", "shipped_experiments", "shipped_studies",
           "study_files", "summarize", "theorem_case", "theorem_violations"]
