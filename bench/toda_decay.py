"""How many Toda particles: the slow mode's time constant, and the measured decay of |y - y_ss| at p_1.

    python bench/toda_decay.py [--sizes 50 100 200] [--t-end 3000]

For each n: the time constant of the linearization's slowest mode
(``toda.slowest_decay_rate``), and the largest difference of p_1 between two
trajectories under the benchmark's input, one from x0 = 0 and one from a draw of
x0 ~ N(0, 0.01 I) (seed 0), over windows of 100 s; and the time to simulate both.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import momentmatch as mm
from momentmatch.benchmarks import toda


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[50, 100, 200])
    parser.add_argument("--t-end", type=float, default=3000.0)
    args = parser.parse_args()
    starts = (100, 200, 400, 600, 1000, 2000)
    print("| n | states | time constant [s] | " + " | ".join(f"max on [{s}, {s + 100}] s" for s in starts)
          + " | simulating one [s] |")
    print("|---:|---:|---:|" + "---:|" * len(starts) + "---:|")
    for n in args.sizes:
        plant, gen = toda.toda_system(n), toda.harmonic_generator()
        t = np.arange(0.0, args.t_end, 0.05)
        start = time.perf_counter()
        rest = mm.simulate(plant, gen, t, np.zeros(2 * n), method="DOP853")
        seconds = time.perf_counter() - start
        drawn = mm.simulate(plant, gen, t, 0.1 * np.random.default_rng(0).standard_normal(2 * n), method="DOP853")
        gap = np.abs(rest.y[:, 0] - drawn.y[:, 0])
        cells = [f"{gap[(t >= s) & (t < s + 100)].max():.1e}" if s + 100 <= args.t_end else "-" for s in starts]
        print(f"| {n} | {2 * n} | {1 / toda.slowest_decay_rate(n):.0f} | " + " | ".join(cells)
              + f" | {seconds:.1f} |", flush=True)


if __name__ == "__main__":
    main()
