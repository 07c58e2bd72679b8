"""The writer's round trip, checked the same way wherever a file is: parse, write, parse again."""

from __future__ import annotations

from strips_apprentice.language import parse_text, write_domain, write_problem
from strips_apprentice.model import Domain, Problem


def _written(parsed: list[object]) -> str:
    return "".join(write_domain(d) if isinstance(d, Domain) else write_problem(d)
                   for d in parsed if isinstance(d, Domain | Problem))


def assert_round_trip(text: str, path: str = "<string>") -> None:
    """parse(write(parse(text))) == parse(text), and the written text is stable (writing the
    parse of the written text gives it back)."""
    parsed = parse_text(text, path)
    written = _written(list(parsed))
    again = parse_text(written, "<written>")
    assert again == parsed
    assert _written(list(again)) == written
