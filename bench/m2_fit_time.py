"""M2 fit time at N = 1500 with the default grids (Monte Carlo 10-fold CV x 5 repetitions).

Prints the median of several fits per benchmark, and, as the baseline in the same
run, the projected cost of the direct CV path: one eigendecomposition of the
1350 x 1350 training kernel per (sigma, fold). Then the S2 fit on an idle machine
and with two busy processes on it, with BLAS pinned to one thread inside the fit
(the default) and with BLAS left at its own thread count (the baseline).

    python bench/m2_fit_time.py [--repeats 5] [--busy 2]
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _timing import median_seconds, show  # noqa: E402

import momentmatch as mm  # noqa: E402
from momentmatch.estimators.kernel import DEFAULT_GAMMAS, DEFAULT_SIGMAS, vanishing_gaussian_kernel  # noqa: E402


def dataset(name: str, seed: int = 0) -> mm.Dataset:
    b = mm.benchmarks.get(name)
    rng = np.random.default_rng(seed)
    return mm.collect_data(b.system, b.generator, b.data_window, b.n_samples, b.noise_variance,
                           x0=b.sample_x0(rng), rng=rng, **b.solver)


def _spin(stop: float) -> None:
    while time.time() < stop:
        pass


def _idle_and_loaded(data: mm.Dataset, busy: int, repeats: int, label: str) -> tuple[float, float]:
    idle, idle_samples = median_seconds(lambda: mm.KernelMoment().fit(data), repeats)
    show(f"s2 idle, {label}", idle, idle_samples)
    stop = time.time() + 3600
    spinners = [multiprocessing.Process(target=_spin, args=(stop,), daemon=True) for _ in range(busy)]
    for p in spinners:
        p.start()
    try:
        loaded, loaded_samples = median_seconds(lambda: mm.KernelMoment().fit(data), repeats)
    finally:
        for p in spinners:
            p.terminate()
    show(f"s2 with {busy} busy processes, {label}", loaded, loaded_samples)
    return idle, loaded


def under_load(data: mm.Dataset, busy: int, repeats: int) -> None:
    """S2 fit, idle and beside ``busy`` spinning processes, with BLAS pinned or not."""
    from unittest import mock

    from momentmatch.estimators import kernel

    for blas, label in ((1, "BLAS pinned to 1 thread"), (None, "BLAS threads left as they are")):
        with mock.patch.object(kernel, "BLAS_THREADS", blas):  # the unpinned baseline, restored after
            idle, loaded = _idle_and_loaded(data, busy, repeats, label)
        print(f"{'':<48s} loaded / idle: {loaded / idle:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--busy", type=int, default=2, help="busy processes for the loaded measurement")
    args = parser.parse_args()
    mm.runtime.configure()
    print(f"M2 default grids: {DEFAULT_SIGMAS.size} sigmas x {DEFAULT_GAMMAS.size} gammas, 10 folds x 5 repetitions; "
          f"{os.cpu_count()} cores, OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}")
    warnings.simplefilter("ignore", mm.GridBoundaryWarning)
    for name in ("s2", "s1"):
        data = dataset(name)
        est = mm.KernelMoment()
        med, samples = median_seconds(lambda: est.fit(data), args.repeats)
        show(f"{name}: KernelMoment().fit, N={data.n_samples}", med, samples)
        print(f"{'':<48s} numerical rank of K per sigma: {est.cv_results_['rank'].tolist()}")

        q = data.q / est.input_scale_
        train = q[:1350]
        k = vanishing_gaussian_kernel(train, train, 1.0)
        eig_med, eig_samples = median_seconds(lambda: np.linalg.eigh(k), 3)
        projected = eig_med * DEFAULT_SIGMAS.size * 50
        show(f"{name}: baseline eigh(1350 x 1350), one (sigma, fold)", eig_med, eig_samples)
        print(f"{'':<48s} projected direct CV ({DEFAULT_SIGMAS.size} sigmas x 50 folds): {projected:.1f} s; "
              f"speed-up {projected / med:.0f}x")
    under_load(dataset("s2"), args.busy, args.repeats)


if __name__ == "__main__":
    main()
