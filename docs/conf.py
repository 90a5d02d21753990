"""Sphinx configuration: MyST Markdown pages, tutorials as MyST notebooks executed at build
time (a tutorial that stops working fails the build), the API reference from the docstrings,
and the CLI page generated from its parser."""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import pinadapt  # noqa: E402

project = "pinadapt"
author = "the pinadapt developers"
copyright = "2026, the pinadapt developers"
release = version = pinadapt.__version__

extensions = [
    "myst_nb",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
]
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
nb_execution_mode = "force"
nb_execution_timeout = 600
nb_execution_raise_on_error = True
nb_merge_streams = True
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autosummary_generate = False
napoleon_numpy_docstring = True
exclude_patterns = [
    "_build",
    "jupyter_execute",
    "**.ipynb_checkpoints",
    "README.md",
    "reference/versions.md",  # included by the install page
]
html_theme = "alabaster"
html_title = f"pinadapt {release}"
html_theme_options = {"description": "Adaptive control of robot manipulators, on Pinocchio"}
suppress_warnings = ["myst.header"]
# every cross-reference must resolve (a renamed function fails the build); the types of other
# packages have no inventory offline, so they are the only ones let through
nitpicky = True
nitpick_ignore_regex = [
    (
        r"py:(class|obj|data)",
        r"(numpy|np|pathlib|collections\.abc|os|abc|concurrent\.futures|typing)\..*",
    ),
    (r"py:(class|obj)", r"(pinocchio|pin)\..*"),
    (r"py:(class|obj)", r"(Path|Any|Callable|Sequence|Mapping|Iterator|Executor)"),
    (r"py:class", r"'.*"),
    (r"py:class", r"pinadapt\..*\._\w+"),  # a private class in an annotation
]


def _prose_attributes() -> None:
    """The project's ``#:`` comments are prose ("the law pinadapt run puts on an arm: …"), not
    napoleon's ``type: description``: keep napoleon from reading the words before a colon as a
    type."""
    from sphinx.ext.napoleon.docstring import GoogleDocstring

    GoogleDocstring._parse_attribute_docstring = lambda self: self._consume_to_end()


_prose_attributes()


def _generated_pages(app) -> None:
    """The reference pages written from the code at every build: the CLI from its own parser,
    the laws with their options and defaults, a Result's fields and metric keys, the versions
    of the packages the build ran with (the install page includes them)."""
    from _cli_page import write
    from _reference_pages import laws_page, result_page, versions_page

    write(HERE / "reference" / "cli.md")
    versions_page(HERE / "reference" / "versions.md")
    laws_page(HERE / "reference" / "laws.md")
    result_page(HERE / "reference" / "result.md")


def setup(app):
    app.connect("builder-inited", _generated_pages)
