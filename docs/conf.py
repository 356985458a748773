"""Sphinx configuration of the eptest-drake documentation: the narrative pages (Markdown, myst-parser), the
examples gallery and the API reference from the docstrings.  Build: python -m sphinx -W -b html docs <dir>."""

import eptest_drake

project = "eptest-drake"
author = "the eptest-drake authors"
release = version = eptest_drake.__version__
extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.viewcode"]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
myst_enable_extensions = ["dollarmath"]
myst_heading_anchors = 3
exclude_patterns = ["_build", "examples/*.py"]
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"
html_theme = "alabaster"
html_static_path = []
# the docstrings cross-reference freely: a reference Sphinx cannot resolve is left as text, not an error
nitpicky = False
suppress_warnings = ["myst.header", "myst.xref_missing", "ref.python", "autodoc.import_object",
                     "docutils", "misc.highlighting_failure"]
