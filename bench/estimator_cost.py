"""What each estimator costs on one S2 Monte Carlo run: fit time and memory, each fit in a fresh process.

For the user guide's "Choosing an estimator". Each (method, run) fit runs in its
own subprocess, which first simulates the run's data (N = 1500) and then fits; the
figures are the fit's wall time, the process's peak RSS
(``resource.getrusage(RUSAGE_SELF).ru_maxrss``: interpreter, imports and data
included) and what the fit added to the peak. M3 and M4 use ``tuner="fast"``
with its defaults and the on-disk compilation cache of ``runtime.configure()``:
the script runs one untimed neural fit first so that the cache is warm, as it is
for every fit after a user's first. The paper protocol's M3 is timed by
``bench/full_protocol.py``.

    python bench/estimator_cost.py [--runs 0 1 2]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
import warnings

#: (label, method of the study registry, its parameters).
FITS = {
    "M1": ("m1", {}),
    "M2": ("m2", {}),
    "M3 (fast)": ("m3", {"tuner": "fast"}),
    "M4 (fast)": ("m4", {"tuner": "fast"}),
}


def child(label: str, run: int) -> dict:
    """One fit in this process: its wall time and memory."""
    import momentmatch as mm
    from momentmatch.methods import get_method

    mm.runtime.configure(blas_threads=1)
    method, params = FITS[label]
    data = mm.benchmarks.get("s2").sample_run(run).data
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    warnings.simplefilter("ignore", mm.MomentMatchWarning)
    estimator = get_method(method).build(params, seed=run)
    start = time.perf_counter()
    estimator.fit(data)
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"label": label, "run": run, "seconds": seconds, "peak_mib": peak / 1024, "added_mib": (peak - before) / 1024}


def fresh(label: str, run: int) -> dict:
    """:func:`child` in a fresh subprocess."""
    out = subprocess.run([sys.executable, __file__, "--child", label, str(run)], capture_output=True, text=True,
                         check=False)
    if out.returncode:
        raise SystemExit(f"{label} run {run}: failed\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--child", nargs=2, metavar=("LABEL", "RUN"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(args.child[0], int(args.child[1]))))
        return
    fresh("M3 (fast)", args.runs[0])  # fills the compilation cache; not timed
    fresh("M4 (fast)", args.runs[0])
    print(f"S2, N = 1500, runs {args.runs}; {os.cpu_count()} cores; medians over the runs, each a fresh process")
    print(f"{'estimator':<12s} {'fit [s]':>9s} {'peak RSS [MiB]':>15s} {'added by the fit [MiB]':>23s}   fit times")
    for label in FITS:
        rows = [fresh(label, run) for run in args.runs]
        med = {key: statistics.median(r[key] for r in rows) for key in ("seconds", "peak_mib", "added_mib")}
        times = ", ".join(f"{r['seconds']:.2f}" for r in rows)
        print(f"{label:<12s} {med['seconds']:9.2f} {med['peak_mib']:15.0f} {med['added_mib']:23.0f}   {times}",
              flush=True)


if __name__ == "__main__":
    main()
