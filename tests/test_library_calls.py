"""The library as a newcomer calls it: solve_problem with what load() gave, a clear TypeError for
anything else, and reports that print as one line."""

from __future__ import annotations

import pytest

from strips_apprentice import load, solve_problem
from strips_apprentice.agent.interactive import EpisodeSummary, SessionSummary
from strips_apprentice.resources import shipped_domains


def test_solve_problem_takes_names_paths_and_what_load_gave() -> None:
    loaded = load("blocksworld", "p4")
    folder = shipped_domains()["blocksworld"]
    reports = [solve_problem("blocksworld", "p4"),
               solve_problem(folder / "domain.pddl", folder / "p4.pddl"),
               solve_problem(loaded), solve_problem(loaded.domain, loaded.problem)]
    assert {r.value for r in reports} == {-10.0}
    assert {r.first_action for r in reports} == {"(pickup b1 b4)"}


@pytest.mark.parametrize(("args", "message"), [
    ((3,), r"domain must be a shipped name, a path, a Loaded or a Domain, not int"),
    (("blocksworld", 4), r"problem must be a name, a path or None, not int"),
    (("domain", "problem"), None),  # names: an InputFileError, not a TypeError
])
def test_a_wrong_type_is_a_type_error_naming_the_parameter(args: tuple, message: str | None
                                                           ) -> None:
    if message is None:
        with pytest.raises(Exception) as caught:
            solve_problem(*args)
        assert not isinstance(caught.value, TypeError)
        return
    with pytest.raises(TypeError, match=rf"^solve_problem\(\): .*{message}$"):
        solve_problem(*args)


def test_what_goes_with_a_loaded_or_a_domain() -> None:
    loaded = load("blocksworld", "p3")
    with pytest.raises(TypeError, match=r"problem must be None when domain is a Loaded"):
        solve_problem(loaded, "p3")
    with pytest.raises(TypeError, match=r"with a Domain, problem must be a Problem .* not str"):
        solve_problem(loaded.domain, "p3")


def test_reports_print_as_one_short_line() -> None:
    report = solve_problem("gridworld", "p5")
    text = repr(report)
    assert "\n" not in text and len(text) < 200, text
    assert text.startswith("SolveReport(gridworld-5: value ") and "states, planner vi" in text
    assert str(report) == text
    session = SessionSummary([EpisodeSummary(1, -3.0, 1.0, 0.0, True, -4.0, 4, True, 0, 0, 0)],
                             "quit")
    assert repr(session) == "SessionSummary(1 episode, 1 demonstrated, ended by quit)"
