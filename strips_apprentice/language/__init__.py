"""The language: the parser (generated from the grammar), parse tree -> model, semantic checks,
writer."""

from strips_apprentice.language.file_size import DEFAULT_MAX_FILE_SIZE, max_file_size
from strips_apprentice.language.loader import (
    STDIN,
    Loaded,
    load,
    load_domain,
    load_each,
    load_problem,
    load_teacher,
    parse_text,
)
from strips_apprentice.language.source import shorten
from strips_apprentice.language.writer import write_condition, write_domain, write_problem

__all__ = ["DEFAULT_MAX_FILE_SIZE", "STDIN", "Loaded", "load", "load_domain", "load_each",
           "load_problem", "load_teacher", "max_file_size", "parse_text", "shorten",
           "write_condition", "write_domain", "write_problem"]
