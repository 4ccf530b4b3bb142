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
    import momentmatch as mm
    from momentmatch.estimators.neural import trainer

    mm.runtime.configure(jax_cache=False if args.cold else None)
    b = mm.benchmarks.get(args.benchmark)
    data, test, _ = b.sample_run(np.random.default_rng(args.seed))
    est = mm.NeuralMoment(activation=args.activation, seed=args.seed)
    start = time.perf_counter()
    est.fit(data)
    wall = time.perf_counter() - start
    fit = mm.fit_index(test.y, est.predict(test.omega))
    print(f"{args.benchmark}, NeuralMoment(activation={args.activation!r}) at the paper's protocol: "
          f"{len(est.trials_)} trainings of {est.iterations_} iterations on {os.cpu_count()} cores")
    programs, compile_seconds = trainer.compilation_summary()
    print(f"wall time {wall:.1f} s ({wall / 60:.2f} min); compiling {compile_seconds:.1f} s "
          f"({programs} programs, summed over threads)")
    print(f"chosen {est.hyperparameters_}, validation MSE {est.val_mse_:.5f}, Fit (17) {fit:.4f}")


if __name__ == "__main__":
    main()
