"""Simulation time per Monte Carlo run: one trajectory through the data and test windows.

For S1 it also compares solvers and the analytic Jacobian against finite differences,
as ratios to the benchmark's own solver setting in the same run. A reduced model
driven by a sampled input is bench/sampled_input.py's.

    python bench/simulation_time.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import replace

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _timing import median_seconds, show  # noqa: E402

import momentmatch as mm  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    mm.runtime.configure()
    for name in ("s1", "s1-periodic", "s2"):
        b = mm.benchmarks.get(name)
        times = np.union1d(b.data_times, b.test_times)
        x0s = iter([b.sample_x0(np.random.default_rng(s)) for s in range(100)])
        med, samples = median_seconds(lambda: mm.simulate(b.system, b.generator, times, next(x0s), **b.solver),
                                      args.repeats)
        show(f"{name}: {b.solver} to t={times[-1]:.1f}", med, samples)
        if name != "s1":
            continue
        x0 = b.sample_x0(np.random.default_rng(0))
        reference = mm.simulate(b.system, b.generator, times, x0, method="Radau", rtol=1e-12, atol=1e-14)
        no_jac = replace(b.system, jac=None)
        variants = {
            "LSODA, analytic Jacobian": (b.system, "LSODA"),
            "LSODA, finite-difference Jacobian": (no_jac, "LSODA"),
            "BDF, analytic Jacobian": (b.system, "BDF"),
            "Radau, analytic Jacobian": (b.system, "Radau"),
        }
        print("  s1 solvers at the default rtol 1e-9, atol 1e-11; error against Radau at rtol 1e-12:")
        for label, (system, method) in variants.items():
            m, s = median_seconds(lambda: mm.simulate(system, b.generator, times, x0, method=method), args.repeats)
            error = np.abs(mm.simulate(system, b.generator, times, x0, method=method).y - reference.y).max()
            show(f"  s1 {label}", m, s)
            print(f"{'':<48s} ratio to {b.solver['method']}: {m / med:.2f}, max |y error| {error:.1e}")


if __name__ == "__main__":
    main()
