"""Sphinx configuration of the documentation site (MyST Markdown pages, autodoc API)."""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

project = "rmcmpc-cosim"
author = "the rmcmpc-cosim authors"
copyright = "the rmcmpc-cosim authors"  # noqa: A001

extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.napoleon"]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "**/_build"]

myst_heading_anchors = 3  # "page.md#a-heading" links, as on GitHub
myst_enable_extensions = ["dollarmath"]

autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "show-inheritance": True}

html_theme = "alabaster"
html_title = "RMCMPC quadrotor attitude control in FMI co-simulation"
html_static_path: list[str] = []

# The docstrings are plain text that write an absolute value as |x|; reStructuredText would
# read that as a substitution. Escape the bars outside inline literals and tables.
_LITERAL = re.compile(r"(``.*?``)")
_TABLE = re.compile(r"\s*(\|\s|\+[-=])")
_BARS = re.compile(r"(?<![\\|\w`])\|([^|\s`][^|\n`]*?)\|(?![\w|`])")


def _escape_bars(app: object, what: str, name: str, obj: object, options: object,
                 lines: list[str]) -> None:
    for i, line in enumerate(lines):
        if _TABLE.match(line):  # a table row or a line block
            continue
        parts = _LITERAL.split(line)
        lines[i] = "".join(p if p.startswith("``") else _BARS.sub(r"\\|\1\\|", p)
                           for p in parts)


def setup(app: object) -> None:
    app.connect("autodoc-process-docstring", _escape_bars)  # type: ignore[attr-defined]
