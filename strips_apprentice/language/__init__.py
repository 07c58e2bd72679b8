"""The language: grammar (compiled once), parse tree -> model, semantic checks, writer."""

from strips_apprentice.language.loader import (
    Loaded,
    load,
    load_domain,
    load_each,
    load_problem,
    load_teacher,
    parse_text,
)
from strips_apprentice.language.writer import write_domain, write_problem

__all__ = ["Loaded", "load", "load_domain", "load_each", "load_problem", "load_teacher",
           "parse_text", "write_domain", "write_problem"]
