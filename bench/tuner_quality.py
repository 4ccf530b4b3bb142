"""Tuner quality: the paper's GLIS-r protocol against the fast tuner and random sampling, for M3.

On s2 and s1-periodic, the Monte Carlo runs 1-20 (run r uses seed r):

  paper        GLIS-r per (L, n1) pair, 12 x 100 trainings of 5000 iterations (runs 1-6);
  fast         NeuralMoment(tuner="fast") as it was up to 0.2: TPE over all of Gamma with successive
               halving, 336 trainings, the single best kept (FAST_SEARCH; bench/tuner_curve.py
               measures today's defaults);
  fast-random  the same schedule and iterations with random sampling (isolates the sampler);
  random       the paper's schedule with random search for GLIS-r (runs 1-6; not run by default).

The two random baselines are not the library's: _tuner_baselines.py runs the
library's schedules with random samplers, through the searches' hooks.

Each fit runs in a fresh process. The first run of each (benchmark, tuner) runs
cold (no persistent compilation cache), the others warm (compiled programs on
disk). Every finished fit is appended to a JSON-lines store, so the script
resumes where it stopped, across sessions, and reuses what is there; ``--report``
only prints the table. For each tuner it prints the median and IQR of the Fit (17)
and of the validation MSE, the iterations per fit, the warm and cold wall times,
and, on the runs every tuner has, the median of the per-run Fit differences
(fast minus paper).

    python bench/tuner_quality.py [--store bench/results/tuner_quality.jsonl]
                                       [--benchmarks s2 s1-periodic] [--tuners fast fast-random paper random]
                                       [--max-fits N] [--report]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _store import append_record, median_iqr, read_records  # noqa: E402
DEFAULT_STORE = HERE / "results" / "tuner_quality.jsonl"

#: Runs per tuner: the paper protocol's (and its schedule's) are the expensive ones.
RUNS = {"paper": range(1, 7), "fast": range(1, 21), "fast-random": range(1, 21), "random": range(1, 7)}

#: The fast search this script's store holds: 336 trainings and one network, the 0.2 defaults.
FAST_SEARCH = {"n_trainings": 336, "ensemble": 1, "splits": 1}

#: The tuners compared when --tuners is not given.
DEFAULT_TUNERS = ["fast", "fast-random", "paper"]


def estimator(tuner: str, **params):
    """The estimator of one column of the comparison, with NeuralMoment's ``params``."""
    import momentmatch as mm

    from _tuner_baselines import fast_random_estimator, random_estimator

    if tuner == "paper":
        return mm.NeuralMoment(tuner="glisr", **params)
    if tuner == "fast":
        return mm.NeuralMoment(tuner="fast", **FAST_SEARCH, **params)
    if tuner == "fast-random":
        return fast_random_estimator(**FAST_SEARCH, **params)
    return random_estimator(**params)


def fit_once(benchmark: str, tuner: str, run: int, cold: bool) -> dict:
    """One M3 fit in this process; its record."""
    import momentmatch as mm
    from momentmatch.estimators.neural import trainer

    mm.runtime.configure(jax_cache=False if cold else None)
    bench = mm.benchmarks.get(benchmark)
    data, test, _ = bench.sample_run(run)
    load_before = os.getloadavg()[0]
    est = estimator(tuner, activation="gelu", seed=run)
    start = time.perf_counter()
    est.fit(data)
    wall = time.perf_counter() - start
    programs, compile_seconds = trainer.compilation_summary()
    return {
        "benchmark": benchmark, "tuner": tuner, "run": run, "cold": cold,
        "fit": mm.fit_index(test.y, est.predict(test.omega)), "val_mse": est.val_mse_,
        "iterations": int(sum(t["iterations"] for t in est.trials_)), "trainings": len(est.trials_),
        "wall_seconds": wall, "compile_seconds": compile_seconds, "programs": programs,
        "hyperparameters": est.hyperparameters_, "cores": os.cpu_count(),
        "load_before": load_before, "load_after": os.getloadavg()[0], "finished_at": time.time(),
    }


def load(store: Path) -> dict:
    """The store's records by (benchmark, tuner, run)."""
    return {(r["benchmark"], r["tuner"], r["run"]): r for r in read_records(store)}


def run_missing(store: Path, benchmarks, tuners, max_fits: int | None) -> None:
    """Fit every missing (benchmark, tuner, run) in a fresh process; append each to the store."""
    records = load(store)
    todo = [(b, t, r) for t in tuners for b in benchmarks for r in RUNS[t] if (b, t, r) not in records]
    # The runs every tuner has first, the paper protocol's long fits after the cheap ones.
    todo.sort(key=lambda key: (key[2] > max(RUNS["paper"]), key[1] in ("paper", "random"), key[2], key[0], key[1]))
    for k, (benchmark, tuner, run) in enumerate(todo[:max_fits]):
        cold = not any(key[:2] == (benchmark, tuner) for key in records)
        print(f"[{k + 1}/{len(todo)}] {benchmark} {tuner} run {run} ({'cold' if cold else 'warm'}) ...", flush=True)
        cmd = [sys.executable, __file__, "--one", benchmark, tuner, str(run)] + (["--cold"] if cold else [])
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        record = json.loads(out.strip().splitlines()[-1])
        append_record(store, record)
        records[(benchmark, tuner, run)] = record
        print(f"    Fit {record['fit']:.4f}, val MSE {record['val_mse']:.3e}, {record['wall_seconds']:.1f} s", flush=True)


def report(store: Path, benchmarks, tuners) -> None:
    records = load(store)
    print(f"{'benchmark':12s} {'tuner':12s} {'runs':>4s}  {'Fit median [IQR]':30s} {'val MSE median [IQR]':34s} "
          f"{'iterations':>10s} {'warm s':>7s} {'cold s':>7s}")
    for b in benchmarks:
        for t in tuners:
            mine = [r for (rb, rt, _), r in sorted(records.items()) if rb == b and rt == t]
            warm = [r["wall_seconds"] for r in mine if not r["cold"]]
            cold = [r["wall_seconds"] for r in mine if r["cold"]]
            its = sorted({r["iterations"] for r in mine})
            print(f"{b:12s} {t:12s} {len(mine):4d}  {median_iqr([r['fit'] for r in mine], '.4g'):30s} "
                  f"{median_iqr([r['val_mse'] for r in mine], '.4g'):34s} "
                  f"{'/'.join(map(str, its)) if its else '-':>10s} "
                  f"{np.median(warm) if warm else float('nan'):7.1f} {np.median(cold) if cold else float('nan'):7.1f}")
        for other in [t for t in tuners if t != "fast"]:
            runs = sorted({r for (rb, rt, r) in records if rb == b and rt == other}
                          & {r for (rb, rt, r) in records if rb == b and rt == "fast"})
            if runs:
                d_fit = [records[(b, "fast", r)]["fit"] - records[(b, other, r)]["fit"] for r in runs]
                ratio = [records[(b, "fast", r)]["val_mse"] / records[(b, other, r)]["val_mse"] - 1 for r in runs]
                print(f"  {b}: fast minus {other} on runs {runs[0]}-{runs[-1]} ({len(runs)}): median Fit difference "
                      f"{np.median(d_fit):+.4f}; fast has the lower validation MSE in {sum(v < 0 for v in ratio)}/"
                      f"{len(runs)}, median relative difference {100 * np.median(ratio):+.2f}%")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--store", type=Path, default=DEFAULT_STORE)
    parser.add_argument("--benchmarks", nargs="+", default=["s2", "s1-periodic"])
    parser.add_argument("--tuners", nargs="+", default=DEFAULT_TUNERS, choices=list(RUNS))
    parser.add_argument("--max-fits", type=int, default=None, help="stop after this many new fits")
    parser.add_argument("--report", action="store_true", help="print the table of the stored fits only")
    parser.add_argument("--one", nargs=3, metavar=("BENCHMARK", "TUNER", "RUN"), help=argparse.SUPPRESS)
    parser.add_argument("--cold", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        benchmark, tuner, run = args.one
        print(json.dumps(fit_once(benchmark, tuner, int(run), args.cold), sort_keys=True))
        return
    if not args.report:
        run_missing(args.store, args.benchmarks, args.tuners, args.max_fits)
    report(args.store, args.benchmarks, args.tuners)


if __name__ == "__main__":
    main()
