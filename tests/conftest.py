"""Shared fixtures: an LTI system whose moment is known in closed form."""

from __future__ import annotations

import pytest

import momentmatch as mm
from closed_forms import LTICase, make_lti


@pytest.fixture
def lti() -> LTICase:
    return make_lti()


@pytest.fixture
def lti_data(lti) -> mm.Dataset:
    """Noise-free steady-state data: the transient (slowest mode e^{-t}) is gone by t = 30."""
    return mm.collect_data(lti.system, lti.generator, window=(30.0, 40.0), n_samples=300)


def pytest_collection_modifyitems(items):
    """The ``slow`` tests first (real clusters, SLURM), the rest after, each in its order.

    On pytest-xdist's workers (make test), a long test that starts last keeps one
    worker busy after the other has run out of tests; started first, it overlaps with
    the many short ones.
    """
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
