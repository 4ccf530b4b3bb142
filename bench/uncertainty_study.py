"""Issue 37: are the bands of predict(omega, return_std=True) calibrated? (docs/uncertainty.md)

    python bench/uncertainty_study.py calibrate --runs 6
    python bench/uncertainty_study.py run --workers 2
    python bench/uncertainty_study.py keep
    python bench/uncertainty_study.py report --root docs/uncertainty
    python bench/uncertainty_study.py cost --repeats 7
    PYTHONPATH=CHECKOUT/src python bench/uncertainty_study.py fit-cost

``calibrate`` fits M3 (the fast preset's search) on runs 0 to ``--runs - 1`` of
study seed 1 of the benchmarks whose data are steady (s2, ``rl-ladder-100``,
``duffing-two-tone``; s1-periodic's window holds a transient, which no band of the
estimate's own error can cover), and prints, per run and pooled, the 95% quantile
of ``|W - W_hat| / spread`` over 1.96: the factor that puts the noise-free output in
the band ``W_hat +- 1.96 factor spread`` at 95% of the test states of those runs.
``bagging.SPREAD_FACTOR`` is the pooled value, rounded up to two digits. Each run's
ratios go to ``results/uncertainty/calibration.jsonl`` as it finishes.

``run`` is the study that judges them, on seed 2, runs apart from those of the
calibration: M1 (BIC, and as printed), M2 and M3 (fast) on the four benchmarks of
issue 36 and on S1 as printed, whose test window lies beyond the data's arc (F1).
Each record holds the observed coverage of the 95% band, the coverage at every
nominal level and the median std / |error| (``momentmatch.study.runner``). ``keep``
copies its records to ``docs/uncertainty``; ``report`` prints the tables and draws the
reliability diagram there.

``cost`` times M2's predict on 10^4 test points of s2 run 0 (N = 1500): the first
call with the std, which builds and caches the factor, in a fresh estimator each
of ``--repeats`` times (their median), then later calls with and without it and
the loop as it was before, three of each per repeat in a seeded random order
(medians); and the saved model's size.
``fit-cost`` times M1's and M2's fits there and gives their saved sizes, with the
momentmatch that ``PYTHONPATH`` names: run it in turn with two checkouts to compare.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _store import append_record, median_iqr, read_records  # noqa: E402

ROOT = Path("results/uncertainty")
KEPT = Path("docs/uncertainty")
#: Steady data: the runs that calibrate M3's factor.
CALIBRATION_BENCHMARKS = ("s2", "rl-ladder-100", "duffing-two-tone")
BENCHMARKS = ("s2", "s1-periodic", "rl-ladder-100", "duffing-two-tone", "s1")
METHODS = ("m1", "m1-printed", "m2", "m3")
#: The fast preset's M3 search, written out (src/momentmatch/study/presets/fast.toml).
FAST_SEARCH = ('kind = "fast"\nn_trainings = 45\nensemble = 1\nsplits = 9\ncandidates = 3\nscreen_splits = 2\n'
               "ema_decay = 0.9\n")


def study_toml(seed: int, runs: int) -> str:
    return (f'name = "uncertainty-seed-{seed}"\nruns = {runs}\nseed = {seed}\n'
            "benchmarks = [" + ", ".join(f'"{b}"' for b in BENCHMARKS) + "]\n\n"
            "[methods.m1]\ndegree = 5\n\n[methods.m1-printed]\n\n[methods.m2]\nn_folds = 10\nn_repeats = 5\n\n"
            "[methods.m3]\n\n[methods.m3.search]\n" + FAST_SEARCH)


def calibrate(args) -> None:
    import momentmatch as mm
    from momentmatch.estimators.neural.bagging import SPREAD_FACTOR
    from momentmatch.methods import get_method
    from momentmatch.study.config import load_preset
    from momentmatch.study.runner import run_seed

    store = ROOT / "calibration.jsonl"
    done = {(r["benchmark"], r["run"]) for r in read_records(store)}
    params = load_preset("fast").methods["m3"]
    for bench in args.benchmarks:
        b = mm.benchmarks.get(bench)
        for run in range(args.runs):
            if (bench, run) in done:
                continue
            seed = run_seed(1, bench, run)
            data, test, _ = b.sample_run(seed)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                est = get_method("m3").build(params, seed=seed % 2**32).fit(data)
            mean, std = est.predict(test.omega, return_std=True, check_extrapolation=False)
            spread = std / SPREAD_FACTOR  # the members' own spread, whatever factor is set now
            ratios = (np.abs(np.asarray(test.y).reshape(mean.shape) - mean) / spread).ravel()
            append_record(store, {"benchmark": bench, "run": run, "members": len(est.members_),
                                  "ratios": ratios.tolist()})
            print(f"{bench} run {run}: {len(est.members_)} members, factor {np.quantile(ratios, 0.95) / 1.96:.3f}",
                  flush=True)
    records = [r for r in read_records(store) if r["benchmark"] in args.benchmarks and r["run"] < args.runs]
    pooled = np.concatenate([r["ratios"] for r in records])
    for bench in args.benchmarks:
        mine = [np.quantile(r["ratios"], 0.95) / 1.96 for r in records if r["benchmark"] == bench]
        print(f"{bench}: per-run factors {median_iqr(mine, '.2f')}")
    print(f"pooled over {len(records)} runs: factor {np.quantile(pooled, 0.95) / 1.96:.3f}")


def run(args) -> None:
    folder = ROOT / f"seed-{args.seed}"
    folder.mkdir(parents=True, exist_ok=True)
    config = ROOT / f"seed-{args.seed}.toml"
    config.write_text(study_toml(args.seed, args.runs))
    subprocess.run([sys.executable, "-m", "momentmatch", "reproduce", "--config", str(config), "--out", str(folder),
                    "--workers", str(args.workers)], check=True)


def keep(args) -> None:
    KEPT.mkdir(parents=True, exist_ok=True)
    folder = ROOT / f"seed-{args.seed}"
    subprocess.run([sys.executable, "-m", "momentmatch", "export", str(folder), "--csv", str(folder / "fits.csv")],
                   check=True)
    for name in ("fits.csv", "fits.study.json"):
        shutil.copy(folder / name, KEPT / name)
    shutil.copy(ROOT / f"seed-{args.seed}.toml", KEPT / "study.toml")


def _order(rows) -> tuple[list[str], list[str]]:
    """The benchmarks and methods of ``rows`` in the study's order (fits.csv sorts them by name)."""
    benchmarks = [b for b in BENCHMARKS if any(r.benchmark == b for r in rows)]
    methods = [m for m in METHODS if any(r.method == m for r in rows)]
    return benchmarks, methods


def report_markdown(records) -> str:
    """The coverage table: per benchmark and method, the 95% band's coverage and the median std / |error|."""
    from momentmatch.study.report import band_table_markdown
    from momentmatch.study.summary import summarize_bands

    rows = [r for _, r in records]
    bands = summarize_bands(rows, *_order(rows))
    done = sum(r.status == "done" for r in rows)
    return band_table_markdown(bands) + f"\n{done} tasks done, {len(rows) - done} failed\n"


def report(args) -> None:
    from momentmatch.study.figures import plot_reliability
    from momentmatch.study.records import read_fits_csv
    from momentmatch.study.summary import summarize_bands

    root = Path(args.root) if args.root else ROOT / f"seed-{args.seed}"
    records = read_fits_csv(root / "fits.csv")
    print(report_markdown(records))
    rows = [r for _, r in records]
    bands = summarize_bands(rows, *_order(rows))
    plot_reliability([root / "reliability.png"], bands)
    print(f"wrote {root / 'reliability.png'}")


def cost(args) -> None:
    import momentmatch as mm
    from momentmatch.estimators.kernel import _PREDICT_CHUNK, vanishing_gaussian_kernel

    warnings.simplefilter("ignore")  # the steady-state test's verdicts: not what is timed
    run = mm.benchmarks.get("s2").sample_run(0)
    est = mm.KernelMoment().fit(run.data)
    omega = np.random.default_rng(0).permutation(run.test.omega)[:10_000]
    with tempfile.TemporaryDirectory() as folder:
        est.save(Path(folder) / "m2")
        size = sum(p.stat().st_size for p in (Path(folder) / "m2").iterdir())

    def timed(fn) -> float:
        start = time.perf_counter()
        fn()
        return time.perf_counter() - start

    def as_before() -> np.ndarray:
        """predict's loop before issue 37, the kernel chunk a temporary: the baseline."""
        q = fresh._scaled_input(omega)
        out = np.empty((q.shape[0], fresh.coef_.shape[1]))
        for start in range(0, q.shape[0], _PREDICT_CHUNK):
            rows = slice(start, start + _PREDICT_CHUNK)
            out[rows] = vanishing_gaussian_kernel(q[rows], fresh.centers_, fresh.sigma_) @ fresh.coef_
        return out

    plain, first, later, before = [], [], [], []
    calls = {"plain": (plain, lambda: fresh.predict(omega, check_extrapolation=False)),
             "later": (later, lambda: fresh.predict(omega, return_std=True, check_extrapolation=False)),
             "before": (before, as_before)}
    order = np.random.default_rng(0)
    est.predict(omega, check_extrapolation=False)  # the process's own first call: pages, caches
    for _ in range(args.repeats):
        fresh = mm.KernelMoment.from_state(est.to_state())
        first.append(timed(lambda: fresh.predict(omega, return_std=True, check_extrapolation=False)))
        for _ in range(3):  # in a seeded random order each time, so that none gains from its place
            for name in order.permutation(list(calls)):
                times, call = calls[name]
                times.append(timed(call))
    rank = fresh._std_cache[1].shape[0]
    print(f"M2 on s2 run 0: N = {est.n_samples_}, sigma = {est.sigma_:.3g}, gamma = {est.gamma_:.3g}, "
          f"the factor's rank {rank}; 10^4 test points, medians of {args.repeats} first calls and "
          f"{len(plain)} later ones")
    print(f"predict as before issue 37:     {np.median(before):.3f} s")
    print(f"predict:                        {np.median(plain):.3f} s")
    print(f"first predict(return_std=True): {np.median(first):.3f} s ({np.median(first) / np.median(plain):.2f}x)")
    print(f"later predict(return_std=True): {np.median(later):.3f} s ({np.median(later) / np.median(plain):.2f}x)")
    print(f"saved model: {size} bytes")


def fit_cost(args) -> None:
    """M1's and M2's fit on s2 run 0 and their saved size, with whichever momentmatch is imported."""
    import momentmatch as mm

    warnings.simplefilter("ignore")
    run = mm.benchmarks.get("s2").sample_run(0)
    for name, make in (("M1", mm.PolynomialMoment), ("M2", mm.KernelMoment)):
        times = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            est = make().fit(run.data)
            times.append(time.perf_counter() - start)
        with tempfile.TemporaryDirectory() as folder:
            est.save(Path(folder) / "model")
            size = sum(p.stat().st_size for p in (Path(folder) / "model").iterdir())
        print(f"{name} fit {np.median(times):.3f} s (median of {args.repeats}), saved {size} bytes", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    c = sub.add_parser("calibrate")
    c.add_argument("--runs", type=int, default=6)
    c.add_argument("--benchmarks", nargs="+", default=list(CALIBRATION_BENCHMARKS))
    r = sub.add_parser("run")
    r.add_argument("--seed", type=int, default=2)
    r.add_argument("--runs", type=int, default=21)
    r.add_argument("--workers", type=int, default=2)
    k = sub.add_parser("keep")
    k.add_argument("--seed", type=int, default=2)
    p = sub.add_parser("report")
    p.add_argument("--seed", type=int, default=2)
    p.add_argument("--root", default=None)
    t = sub.add_parser("cost")
    t.add_argument("--repeats", type=int, default=7)
    f = sub.add_parser("fit-cost")
    f.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    commands = {"calibrate": calibrate, "run": run, "keep": keep, "report": report, "cost": cost, "fit-cost": fit_cost}
    commands[args.command](args)


if __name__ == "__main__":
    main()
