"""M2 fit time at N = 1500 with the default grids (Monte Carlo 10-fold CV x 5 repetitions).

Prints the median of several fits per benchmark, and, as the baseline in the same
run, the projected cost of the direct CV path: one eigendecomposition of the
1350 x 1350 training kernel per (sigma, fold).

    python benchmarks/m2_fit_time.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import sys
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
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


if __name__ == "__main__":
    main()
