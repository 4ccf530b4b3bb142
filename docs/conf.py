"""Sphinx configuration of the momentmatch documentation: ``make docs`` builds it offline, warnings as errors."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent / "_ext"))

project = "momentmatch"
author = "the momentmatch developers"

extensions = ["myst_parser", "numpydoc", "sphinx.ext.autosummary", "sphinx_gallery.gen_gallery",
              "render_check"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
# The folder of the committed study: its README and the tables that reproduction.md embeds.
exclude_patterns = ["_build", "reproduction/*.md", "auto_examples/*.ipynb", "auto_examples/*.py", "auto_examples/*.zip"]
templates_path = ["_templates"]
html_theme = "furo"
html_title = "momentmatch"
myst_heading_anchors = 3

autosummary_generate = True
numpydoc_show_class_members = False
numpydoc_xref_param_type = True
# Type words of the docstrings that are not objects.
numpydoc_xref_ignore = {"optional", "shape", "of", "or", "as", "n", "k", "d_y", "d_omega", "d_q", "n_features", "n_inputs",
                        "n_centers", "n_states", "n_outputs", "array_like", "callable", "default", "same", "True",
                        "False", "mapping", "estimator", "path", "n_periods"}
# Type words that name the package's own classes, from modules that document them under other names.
numpydoc_xref_aliases = {name: f"momentmatch.{name}" for name in ("NonlinearSystem", "SignalGenerator", "ValidationError",
                                                                   "MomentMatchError")}
numpydoc_xref_aliases |= {name: f"momentmatch.study.{name}" for name in ("TaskRecord", "FitSummary", "SessionStats",
                                                                         "TaskResult", "StudyMismatchError")}
numpydoc_xref_aliases["Path"] = "pathlib.Path"
# Python's own types, shown by name: the offline build has no inventory to link them to.
BUILTIN_TYPES = ("int", "float", "str", "bool", "tuple", "list", "dict", "bytes", "object", "None", "type")
numpydoc_xref_aliases |= {name: name for name in BUILTIN_TYPES}
nitpicky = True
# The objects of other projects: the build is offline (CI reaches no inventory), so they are not linked.
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|python|scipy|control|jax|optax|dask|distributed|matplotlib|sklearn|os|pathlib)[.:].*"),
    (r"term", r"(numpy|python):.*"),
    (r"ref", r"python:.*"),
]
nitpick_ignore_regex.append((r"py:.*", "|".join(BUILTIN_TYPES)))
# Internal: the task a TaskResult ran; its benchmark, method, run and seed are in the record.
nitpick_ignore = [("py:class", "momentmatch.study.runner.Task")]
# The benchmark factories' signatures say "-> Benchmark", defined in momentmatch.benchmarks.base and
# documented as momentmatch.Benchmark: the annotation is not linked (numpy's aliases do not reach signatures).
nitpick_ignore.append(("py:class", "momentmatch.benchmarks.base.Benchmark"))
# Internal: M1's and M2's mixin of partial_fit, named in their bases; its method is on their pages.
nitpick_ignore.append(("py:class", "momentmatch.estimators.window.MovingWindow"))

# The examples run at every build, in one process, each ending in a figure.
sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "only_warn_on_example_error": False,
    "abort_on_example_error": True,
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "min_reported_time": 1,
    "show_memory": False,
    # Each API page lists the examples that use its object (the autosummary templates' minigallery).
    "doc_module": ("momentmatch",),
    "backreferences_dir": "api/generated/backreferences",
}
