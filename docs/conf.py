"""Sphinx configuration of the crawler_gym docs: furo + MyST (gymnasium's own docs stack) and autodoc.

Build: ``python -m sphinx -W --keep-going -n -b html docs docs/_build/html`` (``pip install -e ".[docs]"``). The env
pages and the API reference are the modules' docstrings (autodoc), so importing crawler_gym is part of the build;
nothing trains and no env is stepped.
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS.parent))  # the checkout's crawler_gym, also without an install
sys.path.insert(0, str(DOCS / "_ext"))
os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # imports only; no kernel runs
os.environ.setdefault("MPLBACKEND", "Agg")

from sphinx.application import Sphinx  # noqa: E402
from sphinx.ext.napoleon import Config as NapoleonConfig  # noqa: E402
from sphinx.ext.napoleon.docstring import GoogleDocstring  # noqa: E402

from crawler_gym import __version__  # noqa: E402

project = "crawler_gym"
author = "crawler_gym contributors"
copyright = "crawler_gym contributors, MIT License"  # noqa: A001  (Sphinx's name)
release = __version__
version = __version__

extensions = ["myst_parser", "sphinx.ext.autodoc", "envcards"]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
# docs/results/ and docs/figures/ hold data (tables written by the tools, JSON, CSV, PNG); the pages include the
# tables they show, so the folders are no documents of their own.
exclude_patterns = ["_build", "results/**", "figures/**", "_ext/**", "Thumbs.db", ".DS_Store"]

# MyST: headings up to ### get anchors, so [text](page.md#a-heading) links are checked by the build.
myst_heading_anchors = 3
myst_enable_extensions = ["colon_fence", "deflist"]

# autodoc: members in source order, type hints in the description (the signatures stay readable).
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_description_target = "documented_params"
# The class docstring and __init__'s; gymnasium's docstrings of inherited methods stay gymnasium's.
autoclass_content = "both"
autodoc_inherit_docstrings = False
# Double-backtick literals are the docstrings' code; a single-backtick name is a literal too, not a reference.
default_role = "literal"

# Nitpicky (-n): every reference must resolve, except to libraries whose inventories the offline build cannot
# fetch (no intersphinx) and to the standard library's and typing's names in signatures.
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|np|npt|gymnasium|gym|stable_baselines3|sb3_contrib|torch|ray|numba|pygame)(\..*)?"),
    (r"py:.*", r"(collections\.abc|typing|pathlib|os|dataclasses|argparse|enum|types)\..*"),
    (r"py:class", r"(Path|Any|Callable|Mapping|Sequence|Iterable|Iterator|ndarray|NDArray|Env|VectorEnv|VecEnv)"),
    (r"py:class", r"crawler_gym\.cli_args\.ArgumentParser"),  # argparse's, with one-line errors; not documented
]

html_theme = "furo"
html_title = f"crawler_gym {release}"
html_static_path: list[str] = []
html_theme_options = {"source_repository": "", "navigation_with_keys": True}


# ---------------------------------------------------------------------------------------------------------------
# Docstrings written as plain text, read as reStructuredText
# ---------------------------------------------------------------------------------------------------------------
# The docstrings are written to be read in a terminal (help(), an editor). Three plain-text habits are not RST;
# the docs read them as meant, without touching the sources:
#
# - Google-style ``Args:`` / ``Returns:`` sections of functions and classes (napoleon's Google parser only: its
#   NumPy parser would take an env card's underlined "Arguments" section for a parameter list, and its attribute
#   parser a ``#:`` comment's "text: more" for a type);
# - ``|x|`` for an absolute value, which RST reads as a substitution;
# - an indented block after a blank line (a folder layout, command lines, an aligned list of files), which RST
#   reads as a block quote and trips over its deeper continuation lines: it is shown as a literal block, as it
#   reads in the source.

_NAPOLEON = NapoleonConfig(napoleon_numpy_docstring=False, napoleon_google_docstring=True)
_LITERAL_SPAN = re.compile(r"(``.+?``|`[^`]+`)")
_BARS = re.compile(r"(?<![\\\w])\|(?=[^\s|])([^|]*?[^\s|\\])\|(?!\w)")


def _escape_bars(line: str) -> str:
    """``|x|`` outside inline literals, escaped so that RST shows it rather than substituting it."""
    if re.match(r"\s*(\|\s|\+[-=])", line):  # a grid table or a line block: RST syntax, left alone
        return line
    parts = _LITERAL_SPAN.split(line)
    return "".join(p if i % 2 else _BARS.sub(r"\\|\1\\|", p) for i, p in enumerate(parts))


_LIST_ITEM = re.compile(r"^(\s*)([-*+]|\d+\.|#\.|\(\d+\))\s+")


def _body_indent(line: str) -> int:
    """Where a paragraph's text starts: after a list item's marker, else at the line's indentation."""
    item = _LIST_ITEM.match(line)
    return len(item.group(0)) if item else len(line) - len(line.lstrip())


def _literal_blocks(lines: list[str]) -> list[str]:
    """An indented block after a blank line, deeper than the paragraph before it, becomes a literal block."""
    out: list[str] = []
    body: int | None = None  # text indentation of the paragraph before, None at the start
    i = 0
    while i < len(lines):
        line = lines[i]
        indent = len(line) - len(line.lstrip())
        if line.strip() and i > 0 and not lines[i - 1].strip() and body is not None and indent > body:
            last = next((x for x in reversed(out) if x.strip()), "")
            directive = last.lstrip().startswith("..") or last.rstrip().endswith("::")  # its body, or a literal
            if not directive and not line.lstrip().startswith((">>>", "..", ":")):
                out += [" " * body + "::", ""]
                while i < len(lines) and (not lines[i].strip() or len(lines[i]) - len(lines[i].lstrip()) > body):
                    out.append(lines[i])
                    i += 1
                continue
        if line.strip() and (i == 0 or not lines[i - 1].strip()):
            body = _body_indent(line)
        out.append(line)
        i += 1
    return out


def _plain_text_docstring(app: Sphinx, what: str, name: str, obj: object, options: object, lines: list[str]) -> None:
    if what in ("function", "method", "class"):
        lines[:] = GoogleDocstring(lines, _NAPOLEON, app, what, name, obj, options).lines()
    lines[:] = _literal_blocks([_escape_bars(line) for line in lines])


def setup(app: Sphinx) -> None:
    app.connect("autodoc-process-docstring", _plain_text_docstring)
