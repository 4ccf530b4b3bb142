"""M2 at large N: fit time, peak memory and Fit of the low-rank path, against the exact path.

Each fit runs in a fresh subprocess, which collects its data (the same for every
path: seeded), fits with the default grids, and reports the fit's wall time, the
process's peak RSS (``resource.getrusage(RUSAGE_SELF).ru_maxrss``, data and
interpreter included) and the Fit index (17) on noise-free test outputs. Two
plants: the benchmark s2, sampled at its own rate (N / 30 time units of data), and
a 2-state Duffing oscillator under a harmonic generator. The exact path runs where
it fits (N = 6000 by default); its Fit is printed beside the low-rank one.

    python bench/m2_large_n.py            # N = 6000 both paths, then 20000 and 100000 low-rank
    python bench/m2_large_n.py --quick    # N = 1500 and 3000, both paths
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
import warnings

import numpy as np

import momentmatch as mm

#: s2's sampling rate: N = 1500 samples over 50 time units.
S2_RATE = 30.0

#: Duffing plant: samples per time unit, start of the data (after the transient), noise.
DUFFING_RATE, DUFFING_START, DUFFING_NOISE = 30.0, 60.0, 1e-3

_S = np.array([[0.0, 0.7], [-0.7, 0.0]])


def _s(w):
    return _S @ w


def _l(w):
    return w[:1]


def _duffing(x, u):
    return np.array([x[1], -x[0] - 0.5 * x[0] ** 3 - 0.4 * x[1] + u[0]])


def _output(x, u):
    return x[:1]


def problem(name: str, n: int, seed: int = 0):
    """Data of ``n`` samples, and the noise-free test trajectory, of the plant ``name``."""
    rng = np.random.default_rng(seed)
    if name == "s2":
        b = mm.benchmarks.get("s2")
        x0 = b.sample_x0(rng)
        data = mm.collect_data(b.system, b.generator, (400.0, 400.0 + n / S2_RATE), n,
                               noise_variance=b.noise_variance, x0=x0, rng=rng, **b.solver)
        return data, mm.simulate(b.system, b.generator, b.test_times, x0, **b.solver)
    generator = mm.SignalGenerator(_s, _l, np.array([1.0, 0.0]))
    system = mm.NonlinearSystem(_duffing, _output, 2)
    end = DUFFING_START + n / DUFFING_RATE
    data = mm.collect_data(system, generator, (DUFFING_START, end), n, noise_variance=DUFFING_NOISE, rng=rng)
    return data, mm.simulate(system, generator, np.linspace(end + 10.0, end + 60.0, 1000))


def child(name: str, n: int, solver: str) -> dict:
    """One fit, in this process: the row of the table."""
    data, test = problem(name, n)
    warnings.simplefilter("ignore", mm.MomentMatchWarning)  # grid edges are reported in the row
    start = time.perf_counter()
    est = mm.KernelMoment(solver=solver).fit(data)
    seconds = time.perf_counter() - start
    fit = mm.fit_index(test.y, est.predict(test.omega, check_extrapolation=False))
    i = est.cv_results_["best_index"][0]
    return {"plant": name, "n": n, "path": est.solver_, "seconds": seconds,
            "peak_rss_gib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20,
            "sigma": est.sigma_, "gamma": est.gamma_, "rank": int(est.cv_results_["rank"][i]),
            "centers": int(est.centers_.shape[0]), "fit": float(fit)}


def run(name: str, n: int, solver: str) -> dict:
    """:func:`child` in a fresh subprocess."""
    out = subprocess.run([sys.executable, __file__, "--child", name, str(n), solver],
                         capture_output=True, text=True, check=False)
    if out.returncode:
        raise SystemExit(f"{name} N={n} {solver}: failed\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 1500 and 3000 only")
    parser.add_argument("--child", nargs=3, metavar=("PLANT", "N", "SOLVER"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        name, n, solver = args.child
        print(json.dumps(child(name, int(n), solver)))
        return
    both = (1500, 3000) if args.quick else (6000,)
    low_rank_only = () if args.quick else (20000, 100000)
    plan = [(name, n, solver) for n in both for name in ("s2", "duffing") for solver in ("exact", "low-rank")]
    plan += [("s2", n, "low-rank") for n in low_rank_only]
    print(f"M2, default grids, 10 folds x 5 repetitions; {os.cpu_count()} cores, BLAS pinned to 1 thread in the fit")
    print(f"{'plant':<8s} {'N':>7s} {'path':<9s} {'time [s]':>9s} {'peak RSS [GiB]':>15s} {'sigma':>7s} "
          f"{'gamma':>8s} {'rank':>5s} {'Fit':>8s} {'Fit exact':>10s}")
    exact_fit = {}
    for name, n, solver in plan:
        row = run(name, n, solver)
        if row["path"] == "exact":
            exact_fit[name, n] = row["fit"]
        ref = exact_fit.get((name, n))
        ref_text = f"{ref:10.5f}" if ref is not None and row["path"] != "exact" else f"{'':>10s}"
        print(f"{name:<8s} {n:>7d} {row['path']:<9s} {row['seconds']:9.2f} {row['peak_rss_gib']:15.3f} "
              f"{row['sigma']:7.3g} {row['gamma']:8.2g} {row['rank']:5d} {row['fit']:8.5f} {ref_text}", flush=True)


if __name__ == "__main__":
    main()
