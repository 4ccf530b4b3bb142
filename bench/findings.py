"""Re-measure the findings F1-F3 of docs/design.md on the benchmarks as printed.

    python bench/findings.py

F1: the S1 generator orbit (radius, period) and the disjoint data/test arcs.
F2: attractivity of the reduced models (8) from a perturbed start.
F3: the signal-to-noise variance ratio on each data window.
"""

from __future__ import annotations

import numpy as np

import momentmatch as mm


def main() -> None:
    mm.runtime.configure()
    s1 = mm.benchmarks.get("s1")
    _, test, clean = s1.sample_run(0)
    radius = np.hypot(*np.vstack((clean.omega, test.omega)).T)
    print("F1  S1 generator")
    print(f"    radius {radius[0]:.6f}, drift over [0, 15] s {np.ptp(radius):.1e}; period {s1.generator.period():.4f} s")
    for label, part in (("data [2, 7]", clean), ("test [10, 15]", test)):
        w, y = part.omega, part.y[:, 0]
        print(f"    {label:14s} w1 in [{w[:, 0].min():+.3f}, {w[:, 0].max():+.3f}], "
              f"w2 in [{w[:, 1].min():+.3f}, {w[:, 1].max():+.3f}], y in [{y.min():+.4f}, {y.max():+.4f}]")

    print("F2  reduced-model attractivity (perturbation x max(1, |w0|), contraction to 10% by the end of the test window)")
    for name in ("s1", "s2"):
        b = mm.benchmarks.get(name)
        rom = mm.ReducedModel(b.generator, lambda w: np.zeros((len(w), 1)), b.delta)
        for perturbation in (1e-9, 1e-3, 1e-2, 5e-2):
            reports = [rom.attractivity(float(b.test_times[-1]), perturbation=perturbation, seed=s) for s in range(5)]
            diverged = [r.diverged_at for r in reports if r.diverged_at is not None]
            extra = f", diverged at t = {min(diverged):.0f}..{max(diverged):.0f} s" if diverged else ""
            print(f"    {name} perturbation {perturbation:.0e}: attractive in {sum(map(bool, reports))}/5{extra}")

    print("F3  variance of y on the data window / noise variance")
    for name in ("s1", "s2"):
        b = mm.benchmarks.get(name)
        clean = b.sample_run(0).clean
        print(f"    {name}: {clean.y.var() / b.noise_variance:.1f}")


if __name__ == "__main__":
    main()
