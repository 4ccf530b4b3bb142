"""How the data decide M2's Fit on S2: the number of samples, the noise, and where the window starts.

For the user guide's "Choosing the data". Each row changes one thing of S2's
printed protocol (N = 1500 samples on [400, 450] s, noise variance 1.5e-2), fits
``KernelMoment()`` with its defaults on the Monte Carlo runs that
``Benchmark.sample_run`` draws from the seeds 0 to 4, and scores the Fit (17) on the printed
test window. It also counts the runs whose fit warned that the data hold a
transient (``SteadyStateWarning``).

    python bench/data_choices.py [--runs 0 1 2 3 4]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import warnings

import momentmatch as mm

#: (what changes, the benchmark's fields that change), S2's printed protocol first.
ROWS = [("printed: N = 1500, noise 1.5e-2, window [400, 450]", {})]
ROWS += [(f"N = {n}", {"n_samples": n}) for n in (150, 375, 750, 3000, 6000)]
ROWS += [(f"noise variance {v:g}", {"noise_variance": v}) for v in (1.5e-3, 1.5e-1)]
ROWS += [(f"window [{t0:g}, {t0 + 50:g}]", {"data_window": (t0, t0 + 50.0)}) for t0 in (0.0, 25.0, 50.0, 100.0)]


def scored(benchmark: mm.Benchmark, run: int) -> tuple[float, bool]:
    """The Fit of M2 on one run, and whether its fit warned of a transient."""
    sample = benchmark.sample_run(run)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", mm.MomentMatchWarning)
        moment = mm.KernelMoment().fit(sample.data)
        y_hat = moment.predict(sample.test.omega, check_extrapolation=False)
    transient = any(issubclass(w.category, mm.SteadyStateWarning) for w in caught)
    return mm.fit_index(sample.test.y, y_hat), transient


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    args = parser.parse_args()
    mm.runtime.configure(blas_threads=1)
    s2 = mm.benchmarks.get("s2")
    print(f"S2, M2 (KernelMoment defaults), runs {args.runs}")
    print(f"| data | median Fit | min | max | warned of a transient |\n| --- | ---: | ---: | ---: | ---: |")
    for label, change in ROWS:
        results = [scored(dataclasses.replace(s2, **change), run) for run in args.runs]
        fits = [fit for fit, _ in results]
        warned = sum(transient for _, transient in results)
        print(f"| {label} | {statistics.median(fits):.4f} | {min(fits):.4f} | {max(fits):.4f} | "
              f"{warned}/{len(results)} |", flush=True)


if __name__ == "__main__":
    main()
