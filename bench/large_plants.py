"""Simulation at model-reduction scale: collect_data (N = 1500) on rl-ladder-1000 and toda-100.

    python bench/large_plants.py [--repeats 3] [--dense-cap 600]

For each plant it times four paths, each in a process of its own so that each peak
RSS is its own:

- ``default``: the benchmark as registered (LSODA, with the sparse Jacobian given);
- ``lsoda``: LSODA without a Jacobian;
- ``bdf-dense``: BDF with the Jacobian as a dense array (capped at --dense-cap s);
- ``bdf-sparse``: BDF with the sparse Jacobian (scipy's splu on the CSC matrix).

Then one Monte Carlo run of toda-100 as a study task runs it: the data, the test
trajectory (one simulation, ``Benchmark.sample_run``) and the M2 fit with its
defaults. Times are medians of --repeats (dense BDF: one run).
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time

import numpy as np

PLANTS = ("rl-ladder-1000", "toda-100")
VARIANTS = ("default", "lsoda", "bdf-dense", "bdf-sparse")


def _child(name: str, variant: str) -> None:
    import momentmatch as mm

    bench = mm.benchmarks.get(name)
    plant, options = bench.system, dict(bench.solver)
    if variant == "lsoda":
        plant, options = mm.NonlinearSystem(plant.f, plant.h, plant.n_states), {"method": "LSODA"}
    elif variant == "bdf-dense":
        sparse_jac = plant.jac
        plant = mm.NonlinearSystem(plant.f, plant.h, plant.n_states, jac=lambda x, u: sparse_jac(x, u).toarray())
        options = {"method": "BDF"}
    elif variant == "bdf-sparse":
        options = {"method": "BDF"}
    x0 = bench.sample_x0(np.random.default_rng(0))
    start = time.perf_counter()
    mm.collect_data(plant, bench.generator, bench.data_window, bench.n_samples, bench.noise_variance, x0=x0,
                           rng=1, **options)
    seconds = time.perf_counter() - start
    print(json.dumps({"seconds": seconds, "rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))


def _run(name: str, variant: str, cap: float) -> dict | None:
    try:
        out = subprocess.run([sys.executable, __file__, "--child", name, variant], capture_output=True, text=True,
                             timeout=cap, check=True)
    except subprocess.TimeoutExpired:
        return None
    return json.loads(out.stdout.strip().splitlines()[-1])


def _task_run(repeats: int) -> None:
    import warnings

    import momentmatch as mm
    from momentmatch.study.runner import run_seed

    mm.runtime.configure(blas_threads=1)
    bench = mm.benchmarks.get("toda-100")
    sim, fit = [], []
    for run in range(repeats):
        start = time.perf_counter()
        sample = bench.sample_run(run_seed(0, "toda-100", run))
        middle = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", mm.MomentMatchWarning)
            mm.KernelMoment().fit(sample.data)
        sim.append(middle - start)
        fit.append(time.perf_counter() - middle)
    total = statistics.median(np.add(sim, fit))
    print(f"\ntoda-100, one Monte Carlo run (medians of {repeats}): data + test trajectory "
          f"{statistics.median(sim):.2f} s, M2 fit {statistics.median(fit):.2f} s, total {total:.2f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--dense-cap", type=float, default=600.0)
    parser.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        _child(*args.child)
        return
    print("| plant | path | collect_data median s | runs | peak RSS MiB | vs bdf-dense |")
    print("| --- | --- | ---: | --- | ---: | ---: |")
    for name in PLANTS:
        rows = {}
        for variant in VARIANTS:
            repeats = 1 if variant == "bdf-dense" else args.repeats
            results = [_run(name, variant, args.dense_cap) for _ in range(repeats)]
            done = [r for r in results if r is not None]
            rows[variant] = (statistics.median(r["seconds"] for r in done) if done else None,
                             [r["seconds"] for r in done], max((r["rss_mib"] for r in done), default=None))
        dense = rows["bdf-dense"][0]
        for variant, (median, samples, rss) in rows.items():
            if median is None:
                print(f"| {name} | {variant} | > {args.dense_cap:g} (capped) | - | - | - |", flush=True)
                continue
            ratio = f"{dense / median:.1f}x" if dense else f"> {args.dense_cap / median:.0f}x"
            runs = ", ".join(f"{s:.2f}" for s in samples)
            print(f"| {name} | {variant} | {median:.2f} | {runs} | {rss:.0f} | {ratio} |", flush=True)
    _task_run(args.repeats)


if __name__ == "__main__":
    main()
