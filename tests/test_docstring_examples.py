"""Every public class and function has a numpydoc Examples section, and its examples run as doctests.

Public: the names of ``momentmatch.__all__``, the public functions and classes of
its modules ``benchmarks`` and ``runtime``, and ``momentmatch.study.__all__``, the
names the API reference documents. ``runtime``'s examples change process-wide
settings, so they run in a fresh process.
"""

import doctest
import inspect
import re
import subprocess
import sys

import pytest

import momentmatch as mm
from momentmatch import study

FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def _module_public(module) -> dict:
    return {f"{module.__name__}.{name}": obj for name, obj in vars(module).items()
            if not name.startswith("_") and (inspect.isclass(obj) or inspect.isfunction(obj))
            and obj.__module__ == module.__name__}


def public_objects() -> dict:
    found = {}
    for name in mm.__all__:
        obj = getattr(mm, name)
        found.update(_module_public(obj) if inspect.ismodule(obj) else {f"momentmatch.{name}": obj})
    found.update({f"momentmatch.study.{name}": getattr(study, name) for name in study.__all__})
    return found


PUBLIC = public_objects()
IN_PROCESS = {name: obj for name, obj in PUBLIC.items() if obj.__module__ != "momentmatch.runtime"}


@pytest.mark.parametrize("name", sorted(PUBLIC))
def test_it_has_an_examples_section(name):
    assert re.search(r"^Examples\n-{8}\n>>> ", inspect.getdoc(PUBLIC[name]) or "", re.M), name


@pytest.mark.parametrize("name", sorted(IN_PROCESS))
def test_its_examples_run(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing an example writes lands in the checkout
    tests = doctest.DocTestFinder(recurse=False).find(IN_PROCESS[name], name, globs={})
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    report = []
    for test in tests:
        runner.run(test, out=report.append)
    assert runner.failures == 0, "".join(report)
    assert runner.tries > 0


def test_the_runtime_examples_run_in_a_fresh_process(tmp_path):
    code = ("import doctest, sys, momentmatch.runtime as r; "
            f"f, t = doctest.testmod(r, optionflags={FLAGS}); sys.exit(1 if f or not t else 0)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
