"""One Monte Carlo run of the paper's full protocol for one neural method, end to end.

12 (L, n1) pairs x 100 GLIS-r trainings (50 of them a Latin hypercube) x 5000
iterations, i.e. 1200 trainings, on one S2 (or other benchmark) dataset. Prints
the wall time, the share spent compiling (a fresh process compiles every shape
bucket once; `--cold` disables JAX's persistent cache so that this is counted),
and the resulting Fit.

    python benchmarks/full_protocol.py [--benchmark s2] [--activation gelu] [--cold]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--benchmark", default="s2")
    parser.add_argument("--activation", default="gelu")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cold", action="store_true", help="no persistent compilation cache")
    args = parser.parse_args()
    if args.cold:
        os.environ["MOMENTMATCH_CACHE_DIR"] = ""

    import momentmatch as mm
    from momentmatch.tuning import trainer

    b = mm.benchmarks.get(args.benchmark)
    rng = np.random.default_rng(args.seed)
    times = np.union1d(b.data_times, b.test_times)
    traj = mm.simulate(b.system, b.generator, times, b.sample_x0(rng), **b.solver)
    data = mm.Dataset.from_trajectory(traj.at(np.isin(times, b.data_times)), b.noise_variance, rng, b.generator)
    test = traj.at(np.isin(times, b.test_times))

    compile_seconds = [0.0]
    original = trainer._compiled

    def timed(key, *rest):
        fresh = key not in trainer._COMPILED
        start = time.perf_counter()
        out = original(key, *rest)
        if fresh:
            compile_seconds[0] += time.perf_counter() - start
        return out

    trainer._compiled = timed
    est = mm.NeuralMoment(activation=args.activation, seed=args.seed)
    start = time.perf_counter()
    est.fit(data)
    wall = time.perf_counter() - start
    fit = mm.fit_index(test.y, est.predict(test.omega))
    print(f"{args.benchmark}, NeuralMoment(activation={args.activation!r}) at the paper's protocol: "
          f"{len(est.trials_)} trainings of {est.iterations_} iterations on {os.cpu_count()} cores")
    print(f"wall time {wall:.1f} s ({wall / 60:.2f} min); compiling {compile_seconds[0]:.1f} s "
          f"({len(trainer._COMPILED)} programs, summed over threads)")
    print(f"chosen {est.hyperparameters_}, validation MSE {est.val_mse_:.5f}, Fit (17) {fit:.4f}")


if __name__ == "__main__":
    main()
