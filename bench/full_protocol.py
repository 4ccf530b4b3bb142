"""One Monte Carlo run of the paper's full protocol for one neural method, end to end.

12 (L, n1) pairs x 100 GLIS-r trainings (50 of them a Latin hypercube) x 5000
iterations, i.e. 1200 trainings, on one S2 (or other benchmark) dataset. Prints
the wall time, the share spent compiling (a fresh process compiles every shape
bucket once; `--cold` disables JAX's persistent cache so that this is counted),
and the resulting Fit. Each of the --repeats fits runs in a fresh process, so
that every one of them compiles (with --cold) as a new user's first fit does;
the last lines give the medians.

    python bench/full_protocol.py [--benchmark s2] [--activation gelu] [--cold] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np


def one_fit(args) -> dict:
    import momentmatch as mm
    from momentmatch.estimators.neural import trainer

    mm.runtime.configure(jax_cache=False if args.cold else None)
    b = mm.benchmarks.get(args.benchmark)
    data, test, _ = b.sample_run(np.random.default_rng(args.seed))
    est = mm.NeuralMoment(activation=args.activation, seed=args.seed)
    start = time.perf_counter()
    est.fit(data)
    wall = time.perf_counter() - start
    programs, compile_seconds = trainer.compilation_summary()
    return {"wall": wall, "compile": compile_seconds, "programs": programs, "trainings": len(est.trials_),
            "iterations": est.iterations_, "fit": mm.fit_index(test.y, est.predict(test.omega)),
            "val_mse": est.val_mse_, "chosen": est.hyperparameters_}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--benchmark", default="s2")
    parser.add_argument("--activation", default="gelu")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cold", action="store_true", help="no persistent compilation cache")
    parser.add_argument("--repeats", type=int, default=3, help="fits, each in a fresh process")
    parser.add_argument("--one", action="store_true", help=argparse.SUPPRESS)  # a child process: one fit, as JSON
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one_fit(args)))
        return
    child = [sys.executable, __file__, "--one", "--benchmark", args.benchmark, "--activation", args.activation,
             "--seed", str(args.seed), *(["--cold"] if args.cold else [])]
    print(f"{args.benchmark}, NeuralMoment(activation={args.activation!r}) at the paper's protocol on "
          f"{os.cpu_count()} cores, {'no disk cache' if args.cold else 'disk cache on'}, {args.repeats} fresh processes")
    fits = []
    for k in range(args.repeats):
        out = subprocess.run(child, check=True, capture_output=True, text=True).stdout
        fit = json.loads(out.strip().splitlines()[-1])
        fits.append(fit)
        print(f"  fit {k + 1}: wall {fit['wall']:.1f} s; compiling {fit['compile']:.1f} s ({fit['programs']} programs, "
              f"summed over threads); {fit['trainings']} trainings of {fit['iterations']} iterations; "
              f"validation MSE {fit['val_mse']:.5f}, Fit (17) {fit['fit']:.4f}", flush=True)
    wall = statistics.median(f["wall"] for f in fits)
    print(f"median wall time {wall:.1f} s ({wall / 60:.2f} min); median compiling "
          f"{statistics.median(f['compile'] for f in fits):.1f} s; chosen {fits[-1]['chosen']}, "
          f"Fit (17) {statistics.median(f['fit'] for f in fits):.4f}")


if __name__ == "__main__":
    main()
