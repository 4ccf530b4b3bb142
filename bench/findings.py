"""Re-measure the findings F1-F3 of docs/design.md on the benchmarks as printed.

    python bench/findings.py [--figures DIR]

F1: the S1 generator orbit (radius, period) and the disjoint data/test arcs.
F2: attractivity of the reduced models (8) from a perturbed start.
F3: the signal-to-noise variance ratio on each data window.

``--figures DIR`` also draws F1 (the S1 orbit, with the data arc and the test
arcs of s1 and s1-periodic) and F3 (S2's output on its data window, clean and
measured) into DIR as ``f1_s1_arcs.png`` and ``f3_s2_noise.png``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import momentmatch as mm


def draw_figures(folder: Path) -> None:
    """F1 and F3 as PNG figures in ``folder``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(4.8, 4.8))
    angle = np.linspace(0, 2 * np.pi, 400)
    s1 = mm.benchmarks.get("s1")
    _, test, clean = s1.sample_run(0)
    radius = float(np.hypot(*clean.omega[0]))
    ax.plot(radius * np.cos(angle), radius * np.sin(angle), color="0.85", lw=6, label="generator orbit")
    ax.plot(*clean.omega.T, lw=2.5, label="data window [2, 7] s (both)")
    ax.plot(*test.omega.T, lw=2.5, label="s1 test window [10, 15] s")
    periodic = mm.benchmarks.get("s1-periodic").sample_run(0).test
    ax.plot(*periodic.omega.T, ls="--", lw=1.5, color="k", label="s1-periodic test window [2 + T, 7 + T] s")
    ax.set(xlabel="w1", ylabel="w2", aspect="equal", title="F1: S1's test arc lies off its data arc")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(folder / "f1_s1_arcs.png", dpi=120)
    plt.close(fig)

    s2 = mm.benchmarks.get("s2")
    run = s2.sample_run(0)
    fig, ax = plt.subplots(figsize=(7, 3))
    ax.plot(run.clean.t, run.data.z[:, 0], ".", ms=1.5,
            color="0.6", label="measured (with noise)")
    ax.plot(run.clean.t, run.clean.y[:, 0], lw=1, label="noise-free")
    ratio = run.clean.y.var() / s2.noise_variance
    ax.set(xlabel="t [s]", ylabel="y", title=f"F3: S2's data window, variance ratio {ratio:.1f} (the paper: SNR about 10)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(folder / "f3_s2_noise.png", dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figures", type=Path, help="also draw F1 and F3 into this folder")
    args = parser.parse_args()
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
    if args.figures:
        draw_figures(args.figures)
        print(f"figures in {args.figures}")


if __name__ == "__main__":
    main()
