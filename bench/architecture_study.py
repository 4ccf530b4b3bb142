"""Issue 36's comparison of the neural architectures, as the paper measures (docs/reproduction.md).

    python bench/architecture_study.py run --seed 1 --benchmarks s2 s1-periodic
    python bench/architecture_study.py run --seed 2 --architectures features --part ladder \
        --benchmarks rl-ladder-100
    python bench/architecture_study.py report --seed 1
    python bench/architecture_study.py keep --seed 1
    python bench/architecture_study.py timing --runs 0 1 2 3 4
    python bench/architecture_study.py report --seed 1 --root docs/reproduction/architectures

``run`` writes one study per architecture, ``m3`` (GeLU, the fast tuner with the
``fast`` preset's settings) with ``architecture = NAME``, under
``results/architectures/seed-S/NAME`` (``NAME-PART`` with ``--part``, a study of
other benchmarks for the same architecture), and runs each with ``momentmatch reproduce
--config``; the ``mlp`` study also runs M1 and M2. Every study of one seed draws the
same data for run r (the data's seed derives from the study seed, the benchmark and
r), so the architectures are compared run by run against M1 and M2. A study resumes
where it stopped.

``keep`` copies each finished study's ``fits.csv`` and ``fits.study.json`` (and its
configuration) to ``docs/reproduction/architectures``, the committed records; ``report
--root`` reads them there. ``timing`` measures each architecture's fit on s2 (the fast search as in the studies)
in a fresh process of its own with an empty compilation cache: the first fit is
the cold one; then one fit on each of ``--runs``, untimed, to compile what they
need, and one more on each, already compiled, with the cache on, and M2's on the
same runs in the same process (warm: the median of those). A
quiet machine is the caller's part.

``report`` prints, per benchmark and architecture, the median Fit and the paired
median minus M2's and minus M1's with their 95% BCa bootstrap intervals
(``momentmatch.study.claims.median_difference``), and the median CPU seconds a task.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from momentmatch.estimators.neural.architectures import ARCHITECTURES
from momentmatch.study.claims import median_cpu_seconds, median_difference
from momentmatch.study.config import load_config
from momentmatch.study.records import read_fits_csv

ROOT = Path("results/architectures")
KEPT = Path("docs/reproduction/architectures")
#: The issue's benchmarks, in the order of the tables.
BENCHMARKS = ("s2", "s1-periodic", "rl-ladder-100", "duffing-two-tone")
#: The fast preset's M3 search, written out (src/momentmatch/study/presets/fast.toml).
FAST_SEARCH = {"kind": "fast", "n_trainings": 45, "ensemble": 1, "splits": 9, "candidates": 3, "screen_splits": 2,
               "ema_decay": 0.9}


def study_toml(seed: int, runs: int, benchmarks: list[str], name: str) -> str:
    """The study of architecture ``name``: ``m3`` with it, and M1 and M2 beside the paper's ``mlp``."""
    lines = [f'name = "architecture-{name}-seed-{seed}"', f"runs = {runs}", f"seed = {seed}",
             "benchmarks = [" + ", ".join(f'"{b}"' for b in benchmarks) + "]", ""]
    if name == "mlp":
        lines += ["[methods.m1]", "degree = 5", "", "[methods.m2]", "n_folds = 10", "n_repeats = 5", ""]
    lines += ["[methods.m3]", f'architecture = "{name}"', "", "[methods.m3.search]"]
    lines += [f"{key} = {json.dumps(value)}" for key, value in FAST_SEARCH.items()]
    return "\n".join(lines) + "\n"


def run(args) -> None:
    folder = ROOT / f"seed-{args.seed}"
    folder.mkdir(parents=True, exist_ok=True)
    for name in args.architectures:
        label = f"{name}-{args.part}" if args.part else name
        config = folder / f"{label}.toml"
        config.write_text(study_toml(args.seed, args.runs, args.benchmarks, name))
        command = [sys.executable, "-m", "momentmatch", "reproduce", "--config", str(config),
                   "--out", str(folder / label), "--workers", str(args.workers)]
        print(" ".join(command), flush=True)
        subprocess.run(command, check=True)


def timing_child(name: str, runs: list[int]) -> dict:
    """One process: the cold fit of ``name`` on s2 (study seed 2, run 20), then warm fits of it and of M2 on ``runs``."""
    import time
    import warnings

    import momentmatch as mm
    from momentmatch.methods import get_method
    from momentmatch.study.runner import run_seed

    mm.runtime.configure()
    warnings.simplefilter("ignore", mm.MomentMatchWarning)
    table = {"architecture": name, "search": FAST_SEARCH}
    bench = mm.benchmarks.get("s2")

    def seconds(method: str, params: dict, run: int) -> float:
        seed = run_seed(2, "s2", run)
        data = bench.sample_run(seed).data
        estimator = get_method(method).build(params, seed=seed % 2**32)
        start = time.perf_counter()
        estimator.fit(data)
        return time.perf_counter() - start

    cold = seconds("m3", table, 20)
    for run in runs:  # compiles what the runs' shapes need: the timed fits below are already compiled
        seconds("m3", table, run)
    warm = [seconds("m3", table, run) for run in runs]
    m2 = [seconds("m2", {"n_folds": 10, "n_repeats": 5}, run) for run in runs]
    return {"architecture": name, "cold": cold, "warm": warm, "m2": m2}


def timing(args) -> None:
    import statistics
    import tempfile

    print("| architecture | cold fit s | warm fit s, median of 5 | M2 beside it, median | warm fits |")
    print("| --- | ---: | ---: | ---: | --- |")
    for name in args.architectures:
        with tempfile.TemporaryDirectory() as cache:
            out = subprocess.run([sys.executable, __file__, "timing-child", name, *map(str, args.runs)], check=True,
                                 capture_output=True, text=True, env={**os.environ, "MOMENTMATCH_CACHE_DIR": cache})
        r = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"| `{name}` | {r['cold']:.1f} | {statistics.median(r['warm']):.2f} | {statistics.median(r['m2']):.2f} | "
              + ", ".join(f"{t:.2f}" for t in r["warm"]) + " |", flush=True)


def keep(args) -> None:
    for fits in sorted((ROOT / f"seed-{args.seed}").glob("*/fits.csv")):
        target = KEPT / fits.parent.relative_to(ROOT)
        target.mkdir(parents=True, exist_ok=True)
        for path in (fits, fits.with_name("fits.study.json")):
            shutil.copy2(path, target / path.name)
        shutil.copy2(fits.parent.with_suffix(".toml"), target.with_suffix(".toml"))
        print(target)


def rows_of(seed: int, root: Path = ROOT):
    """Every finished or failed task of the seed's studies; ``m3`` renamed to its architecture."""
    rows = []
    for fits in sorted((root / f"seed-{seed}").glob("*/fits.csv")):
        name = load_config(fits.parent.with_suffix(".toml")).methods["m3"]["architecture"]
        rows += [replace(r, method=name) if r.method == "m3" else r for _, r in read_fits_csv(fits)]
    return rows


def _interval(d) -> str:
    return f"{d.difference:+.4f} [{d.low:+.4f}, {d.high:+.4f}]"


def report_markdown(seed: int, root: Path = ROOT) -> str:
    """The table of the seed's studies under ``root``, in Markdown, and a line of what ran."""
    rows = rows_of(seed, root)
    seen = {r.benchmark for r in rows}
    benchmarks = [b for b in BENCHMARKS if b in seen] + sorted(seen - set(BENCHMARKS))
    names = [m for m in ("m1", "m2", *ARCHITECTURES) if any(r.method == m for r in rows)]
    lines = ["| benchmark | method | runs | median Fit [IQR] | minus M2's | minus M1's | median CPU s |",
             "| --- | --- | ---: | --- | --- | --- | ---: |"]
    for bench in benchmarks:
        for name in names:
            fits = [r.fit for r in rows if r.benchmark == bench and r.method == name and r.status == "done"]
            if not fits:
                continue
            cells = [_interval(median_difference(rows, bench, name, ref)) if name != ref else "" for ref in ("m2", "m1")]
            label = name.upper() if name in ("m1", "m2") else f"`{name}`"
            low, high = np.percentile(fits, [25, 75])
            lines.append(f"| {bench} | {label} | {len(fits)} | {np.median(fits):.4f} [{low:.4f}, {high:.4f}] | "
                         f"{cells[0]} | {cells[1]} | "
                         f"{median_cpu_seconds(rows, bench, name):.1f} |")
    failed = [r.key for r in rows if r.status == "failed"]
    lines += ["", f"{sum(r.status == 'done' for r in rows)} tasks done, {len(failed)} failed {failed or ''}".rstrip()]
    return "\n".join(lines)


def report(args) -> None:
    print(f"Study seed {args.seed}.\n")
    print(report_markdown(args.seed, Path(args.root)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run")
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--runs", type=int, default=21)
    p.add_argument("--benchmarks", nargs="+", default=list(BENCHMARKS))
    p.add_argument("--architectures", nargs="+", default=list(ARCHITECTURES), choices=list(ARCHITECTURES))
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--part", default="", help="a label of the study's folder, for more benchmarks of an architecture")
    p = sub.add_parser("report")
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--root", default=str(ROOT))
    p = sub.add_parser("keep")
    p.add_argument("--seed", type=int, required=True)
    p = sub.add_parser("timing")
    p.add_argument("--runs", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    p.add_argument("--architectures", nargs="+", default=list(ARCHITECTURES), choices=list(ARCHITECTURES))
    p = sub.add_parser("timing-child")
    p.add_argument("name")
    p.add_argument("runs", type=int, nargs="+")
    args = parser.parse_args()
    if args.command == "timing-child":
        print(json.dumps(timing_child(args.name, args.runs)))
        return
    {"run": run, "report": report, "keep": keep, "timing": timing}[args.command](args)


if __name__ == "__main__":
    main()
