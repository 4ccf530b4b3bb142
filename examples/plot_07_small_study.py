"""
A small Monte Carlo study and its report
========================================

The paper compares the estimators over 51 Monte Carlo runs of each benchmark. A
study is a TOML file (or a preset: ``quick``, ``paper``, ``fast``); each
(benchmark, method, run) is one task, with a seed derived from the study's seed,
so that every method of a run sees the same data. Results go to a SQLite store as
they finish, and running the same study again resumes it. Here: M1 and M2 on two
benchmarks, three runs each, in this process.
"""

import tempfile
from pathlib import Path

import matplotlib.image as mpimg
import matplotlib.pyplot as plt

from momentmatch.study import run_study

workdir = tempfile.TemporaryDirectory()
folder = Path(workdir.name)
(folder / "small.toml").write_text("""
name = "small"
runs = 3
seed = 0
benchmarks = ["s1-periodic", "s2"]

[methods.m1]

[methods.m2]
n_repeats = 2
""")
result = run_study(folder / "small.toml", folder / "out", workers=1)
print(f"{len(result.records)} tasks, {len(result.failed)} failed; the store: {result.store.name}")

# %%
# The report folder holds the Fit table (median, minimum and maximum; the best
# method per benchmark in bold), the box plots of Fig. 4 and the time histories of
# Fig. 5, and an ``index.html`` that shows all of them.
print((result.report.parent / "fit_table.md").read_text())
print(sorted(p.name for p in result.report.parent.iterdir()))

# %%
fig, ax = plt.subplots(figsize=(9, 4.5))
ax.imshow(mpimg.imread(result.report.parent / "boxplots.png"))
ax.set_axis_off()
fig.tight_layout()

# %%
# Running it again does nothing new: every task is done.
again = run_study(folder / "small.toml", folder / "out", workers=1)
print(f"already done: {again.session is None}")
workdir.cleanup()
