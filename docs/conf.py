"""Sphinx configuration of the lmpc-cvx documentation.

Build from the repository root (warnings are errors)::

    pip install ".[docs]"
    sphinx-build -W -b html docs docs/_build/html

The API reference is generated from the packages (``_ext/apigen.py`` writes one page per
module into ``api/generated/``, autosummary one page per object); the gallery runs every
script of ``examples/`` and embeds its output and figures (``auto_examples/``).
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))  # document the working tree, installed or not
sys.path.insert(0, str(DOCS / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")
# the examples' matrices are tiny: more BLAS/OpenMP threads than one only contend (set before NumPy loads)
for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS"):
    os.environ.setdefault(_name, "1")

import apigen  # noqa: E402
from sphinx.ext import autosummary  # noqa: E402

import lmpc_cvx  # noqa: E402

# --- project ---------------------------------------------------------------------------------------
project = "lmpc-cvx"
author = "the lmpc-cvx developers"
copyright = "the lmpc-cvx developers"
release = lmpc_cvx.__version__
version = release

# --- sources ---------------------------------------------------------------------------------------
extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
]
root_doc = "index"
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
templates_path = ["_templates"]
exclude_patterns = ["_build", "_templates", "_ext", "Thumbs.db", ".DS_Store", "auto_examples/*.ipynb"]

# --- markdown (the guides) -------------------------------------------------------------------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
myst_dmath_double_inline = True

# --- API reference ---------------------------------------------------------------------------------
API_MODULES = apigen.write(DOCS / "api" / "generated")
autosummary_generate = True
autosummary_imported_members = False
autodoc_typehints = "none"  # the numpydoc sections give every type
autodoc_member_order = "bysource"
autodoc_preserve_defaults = True
autoclass_content = "class"
numpydoc_show_class_members = False  # the class template lists the members (autodoc)
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True
add_module_names = False


#: abbreviations after which a period does not end the first sentence (``eq. (23)``, ``Figs. 2-11``)
_ABBREVIATIONS = ("eq.", "eqs.", "fig.", "figs.", "e.g.", "i.e.", "vs.", "cf.", "sect.", "no.")


def _summary(doc: list[str], settings: object) -> str:
    """autosummary's first sentence, never cut inside a literal nor after an abbreviation."""
    summary = _extract_summary(doc, settings)
    if summary.count("``") % 2 == 0 and not summary.lower().endswith(_ABBREVIATIONS):
        return summary
    stanza = []
    for line in doc:
        if line.strip():
            stanza.append(line.strip())
        elif stanza:
            break
    text = " ".join(stanza)
    for match in re.finditer(r"\.(\s|$)", text):
        candidate = text[: match.start() + 1]
        if candidate.count("``") % 2 == 0 and not candidate.lower().endswith(_ABBREVIATIONS):
            return candidate
    return text


_extract_summary = getattr(autosummary.extract_summary, "__wrapped__", autosummary.extract_summary)
_summary.__wrapped__ = _extract_summary  # type: ignore[attr-defined]
autosummary.extract_summary = _summary

# --- gallery ---------------------------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": str(DOCS / "auto_examples"),
    "filename_pattern": r"\.py$",  # run every example, not only plot_*.py
    "ignore_pattern": r"__init__\.py",
    "within_subsection_order": "gallery_order.ExampleOrder",
    "doc_module": ("lmpc_cvx", "solvers"),
    "backreferences_dir": str(DOCS / "gen_modules" / "backreferences"),
    "reference_url": {"lmpc_cvx": None, "solvers": None},
    "image_scrapers": ("matplotlib",),
    "abort_on_example_error": True,
    "remove_config_comments": True,
    "min_reported_time": 0,
    "capture_repr": (),
    "download_all_examples": True,
    "show_memory": False,
}

# --- HTML ------------------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"lmpc-cvx {release}"
html_theme_options = {
    "show_toc_level": 2,
    "navigation_with_keys": False,
    "header_links_before_dropdown": 6,  # with the guides' short titles: one row
    "navbar_persistent": ["search-button"],  # an icon (Ctrl+K): one row from 1024 px on
    "secondary_sidebar_items": ["page-toc", "sourcelink"],
}
# no left sidebar on the guides (they have no sub-pages to list) nor on the examples (the
# gallery's index and the pages' previous/next links list them): the article gets its
# full width (60em), in which 88 columns of code and the gallery's figures show whole;
# the API reference keeps it, to move between its pages
html_sidebars = {"*": [], "auto_examples/*": []}
html_show_sourcelink = True
html_last_updated_fmt = None
