"""The figures of the hardening work, from one run: M1 on an LTI plant, M2 under load, `momentmatch list`.

1. M1 on the tests' LTI plant under a harmonic generator (noise variance 1e-4,
   N = 1000, seeds 0-9): the max abs error of the steady-state output on a later
   window of the same orbit, for the default M1 (BIC-selected degree), degree 1,
   and plain least squares on all monomials up to degree 5 (the old default).
2. M2's S2 fit idle and beside busy processes, BLAS pinned (the default) or not
   (``m2_fit_time.under_load``).
3. The wall time of ``momentmatch list`` in a fresh process.

    python bench/hardening.py [--repeats 5] [--busy 2]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))  # the LTI plant of the tests, with its closed-form moment
from _timing import median_seconds, show  # noqa: E402
from closed_forms import make_lti  # noqa: E402
from m2_fit_time import dataset, under_load  # noqa: E402

import momentmatch as mm  # noqa: E402


def m1_on_lti(seeds: range) -> None:
    lti = make_lti()
    later = mm.simulate(lti.system, lti.generator, np.linspace(100.0, 130.0, 2000))
    exact = later.omega @ lti.moment_matrix.T
    variants = {"default (BIC)": {}, "degree 1": {"degree": 1}, "all monomials, degree 5": {"selection": None}}
    errors: dict[str, list[float]] = {name: [] for name in variants}
    print(f"M1 on an LTI plant: max |y_hat - C Pi w| on t in [100, 130], noise 1e-4, N = 1000, seeds "
          f"{seeds.start}-{seeds.stop - 1}")
    for seed in seeds:
        data = mm.collect_data(lti.system, lti.generator, (30.0, 60.0), 1000, noise_variance=1e-4, rng=seed)
        for name, params in variants.items():
            est = mm.PolynomialMoment(**params).fit(data)
            errors[name].append(float(np.max(np.abs(est.predict(later.omega) - exact))))
    for name, values in errors.items():
        print(f"  {name:<26s} median {statistics.median(values):.2e}  worst {max(values):.2e}  "
              f"({', '.join(f'{v:.1e}' for v in values)})")
    ratio = max(d / l for d, l in zip(errors["default (BIC)"], errors["degree 1"]))
    print(f"  default / degree 1, worst seed: {ratio:.2f} (the goal: at most 2)")


def cli_list(repeats: int) -> None:
    command = [str(Path(sys.executable).parent / "momentmatch"), "list"]
    seconds, samples = median_seconds(lambda: subprocess.run(command, check=True, capture_output=True), repeats)
    show("momentmatch list, fresh process", seconds, samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--busy", type=int, default=2, help="busy processes for the loaded M2 measurement")
    args = parser.parse_args()
    mm.runtime.configure()
    print(f"{os.cpu_count()} cores")
    m1_on_lti(range(10))
    warnings.simplefilter("ignore", mm.GridBoundaryWarning)
    under_load(dataset("s2"), args.busy, args.repeats)
    cli_list(args.repeats)


if __name__ == "__main__":
    main()
