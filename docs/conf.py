"""Sphinx configuration of the momentmatch documentation: ``make docs`` builds it offline, warnings as errors."""

project = "momentmatch"
author = "the momentmatch developers"

extensions = ["myst_parser", "numpydoc", "sphinx.ext.autosummary"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
# The folder of the committed study: its README and the tables that reproduction.md embeds.
exclude_patterns = ["_build", "reproduction/*.md"]
templates_path = ["_templates"]
html_theme = "furo"
html_title = "momentmatch"
myst_heading_anchors = 3

autosummary_generate = True
numpydoc_show_class_members = False
numpydoc_xref_param_type = True
# Type words of the docstrings that are not objects.
numpydoc_xref_ignore = {"optional", "shape", "of", "or", "as", "n", "d_y", "d_omega", "d_q", "n_features", "n_inputs",
                        "n_centers", "n_states", "n_outputs", "array_like", "callable", "default", "same", "True",
                        "False", "mapping", "estimator", "path"}
# Type words that name the package's own classes, from modules that document them under other names.
numpydoc_xref_aliases = {name: f"momentmatch.{name}" for name in ("NonlinearSystem", "SignalGenerator", "ValidationError")}
nitpicky = True
# The objects of other projects: the build is offline (CI reaches no inventory), so they are not linked.
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|python|scipy|control|jax|optax|dask|distributed|matplotlib|sklearn|os|pathlib)[.:].*"),
    (r"term", r"(numpy|python):.*"),
    (r"ref", r"python:.*"),
]
