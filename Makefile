# Set-up and main jobs. Everything is installed through pyproject.toml.
PYTHON ?= python3
VENV   := .venv
PIP    := $(VENV)/bin/python -m pip

.PHONY: run test docs bench clean

$(VENV)/bin/python:
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip

# The main job: the quick Monte Carlo study into results/quick (every method, on Dask: all the extras).
run: $(VENV)/bin/python
	$(PIP) install -e ".[all]"
	$(VENV)/bin/momentmatch reproduce --preset quick --out results/quick

# One pytest-xdist worker per core; the SLURM tests share one worker, as they share one queue.
# pip byte-compiles every file it installs, half of the install. With --no-compile Python compiles a
# module when it is first imported and keeps it, which needs PYTHONDONTWRITEBYTECODE unset (here set
# to empty: some machines set it); else each test process compiles its imports anew (docs/performance.md).
test: export PYTHONDONTWRITEBYTECODE :=
test: $(VENV)/bin/python
	$(PIP) install --no-compile -e ".[test]"
	$(VENV)/bin/python -m pytest -n auto --dist loadgroup

# The documentation site into docs/_build/html: warnings are errors, and every cross-reference must resolve.
docs: $(VENV)/bin/python
	$(PIP) install -e ".[docs]"
	$(VENV)/bin/sphinx-build -b html -W --keep-going -n docs docs/_build/html

# Performance scripts; the PyTorch baseline of train_throughput.py needs
# `pip install torch==2.13.0` (a CPU build) and is skipped without it.
bench: $(VENV)/bin/python
	$(PIP) install -e ".[bench]"
	$(VENV)/bin/python bench/m2_fit_time.py
	$(VENV)/bin/python bench/simulation_time.py
	$(VENV)/bin/python bench/sampled_input.py
	$(VENV)/bin/python bench/m2_large_n.py
	$(VENV)/bin/python bench/steady_state.py
	$(VENV)/bin/python bench/findings.py
	$(VENV)/bin/python bench/train_throughput.py
	$(VENV)/bin/python bench/train_profile.py

clean:
	rm -rf $(VENV) results docs/_build docs/api/generated
