"""Issue 38: the moving window's cost, and its convergence as a steady-state signal (docs/design.md).

    python bench/online_estimation.py cost --repeats 5
    python bench/online_estimation.py converge --runs 21
    python bench/online_estimation.py table

``cost`` streams s2 (its data's sampling, 1/30 s, from t = 400 s, where the runs'
data begin) one sample at a time into M1 (the terms that BIC keeps from degree 5 on
run 0's data, window 500) and M2 (run 0's sigma and gamma, window 1000). It times
each of ``--repeats`` passes over 1000 samples after the window has filled, in two
ways: the estimate read once at the pass's end (its reads at each period's check
included), and read after every sample (``coef_``); and, in the same run, the batch
refit of the window that a call would otherwise need (``fit(omega, z)`` with the
same terms, or sigma and gamma, and the window's input scale), and that refit's
core alone (the least squares, or the kernel matrix and its Cholesky factor).
Medians over the repeats.

``converge`` streams runs from t = 0 (s2, s1-periodic, and a plant of our own, a
Duffing oscillator under one tone) into M1 (and M2 on s2), and records per run the
history of the change per period, and, on a transient and a steady window of the
same run, the batch steady-state test (``momentmatch.steady_state``) against
``converged_`` at the window's end, with the transient's size there (the clean
output less the one 40 periods later, at the same generator states) and the band of
a batch M1 fit of the window. S2's transient window is [25, 75] s, where the batch
test missed transients (guide/data.md). Each run's record is appended to
``--out`` as it finishes, and a rerun skips those done; ``table`` prints the
summary from them.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import median_seconds  # noqa: E402

#: s2's sampling interval: 1500 samples on its 50 s data window.
S2_DT = 50.0 / 1499


def stream_of(benchmark, seed: int, t0: float, t1: float, dt: float):
    """A noisy Dataset of one run of ``benchmark`` from ``t0`` to ``t1``, simulated from t = 0 (its x0 and noise from ``seed``)."""
    import momentmatch as mm
    from momentmatch._checks import as_rng

    rng = as_rng("seed", seed)
    x0 = benchmark.sample_x0(rng)
    times = np.arange(t0, t1, dt)
    grid = np.union1d([0.0], times)
    trajectory = mm.simulate(benchmark.system, benchmark.generator, grid, x0, **benchmark.solver)
    clean = trajectory.at(np.isin(grid, times))
    return mm.Dataset.from_trajectory(clean, benchmark.noise_variance, rng, benchmark.generator,
                                      benchmark.system.strictly_proper)


def _per_sample(make, data, window: int, passes: int, read_each: bool) -> list[float]:
    """Seconds per single-sample ``partial_fit`` over ``passes`` passes of 1000 samples after the window filled."""
    est = make()
    om, z, t = data.omega, data.z, data.t
    start = window + 200
    for i in range(start):
        est.partial_fit(om[i], z[i], t=t[i])
    est.coef_  # noqa: B018 - the estimate, computed
    times = []
    for _ in range(passes):
        began = time.perf_counter()
        for i in range(start, start + 1000):
            est.partial_fit(om[i], z[i], t=t[i])
            if read_each:
                est.coef_  # noqa: B018
        est.coef_  # noqa: B018
        times.append((time.perf_counter() - began) / 1000)
        start += 1000
    return times


def cost(args) -> None:
    import momentmatch as mm
    from momentmatch.estimators.kernel import vanishing_gaussian_kernel
    from momentmatch.estimators.polynomial import polynomial_features

    warnings.simplefilter("ignore")  # the steady-state test's verdicts: not what is timed
    s2 = mm.benchmarks.get("s2")
    run = s2.sample_run(0)
    data = stream_of(s2, 0, 400.0, 400.0 + (1400 + 1000 * args.repeats) * S2_DT, S2_DT)
    batch1 = mm.PolynomialMoment().fit(run.data)
    terms = batch1.best_params_["terms"]
    batch2 = mm.KernelMoment().fit(run.data)
    sigma, gamma = batch2.sigma_, batch2.gamma_
    cases = [
        ("M1", 500, lambda: mm.PolynomialMoment(terms=terms, window=500, period=s2.generator.period()),
         lambda scale: mm.PolynomialMoment(terms=terms, input_scale=scale)),
        ("M2", 1000, lambda: mm.KernelMoment(sigmas=[sigma], gammas=[gamma], window=1000,
                                             period=s2.generator.period()),
         lambda scale: mm.KernelMoment(sigmas=[sigma], gammas=[gamma], input_scale=scale)),
    ]
    print(f"s2, one sample a call, from t = 400 s at 1/30 s; M1 with BIC's {len(terms)} terms of degree 5 on run 0, "
          f"M2 at sigma = {sigma:.3g}, gamma = {gamma:.3g}; medians of {args.repeats} passes of 1000 samples")
    for name, window, make, make_batch in cases:
        lazy = statistics.median(_per_sample(make, data, window, args.repeats, read_each=False))
        each = statistics.median(_per_sample(make, data, window, args.repeats, read_each=True))
        est = make()
        est.partial_fit(data.omega[:window], data.z[:window], t=data.t[:window])
        scale = est.input_scale_
        om, z = data.omega[-window:], data.z[-window:]
        refit, _ = median_seconds(lambda: make_batch(scale).fit(om, z), args.repeats)
        q = om / scale
        if name == "M1":
            exponents = np.array(terms)

            def core():
                np.linalg.lstsq(polynomial_features(q, exponents), z, rcond=None)
        else:
            def core():
                gram = vanishing_gaussian_kernel(q, q, sigma)
                gram[np.diag_indices(window)] += window * gamma
                np.linalg.cholesky(gram)
        core_time, _ = median_seconds(core, args.repeats)
        print(f"{name}, window {window}:")
        print(f"  partial_fit, estimate read at the checks and the end: {1e6 * lazy:8.1f} us a sample "
              f"({refit / lazy:6.0f}x faster than the refit, {core_time / lazy:6.0f}x than its core)")
        print(f"  partial_fit, estimate read after every sample:        {1e6 * each:8.1f} us a sample "
              f"({refit / each:6.1f}x, {core_time / each:6.1f}x)")
        print(f"  batch refit of the window, fit(omega, z):              {1e6 * refit:8.1f} us "
              f"(its core: {1e6 * core_time:.1f} us)")


#: A plant of our own for the study: a lightly damped Duffing oscillator driven by one tone, whose
#: transient (damping 0.1: a time constant of 20 s) outlasts many periods of the input (4.83 s).
DUFFING_OMEGA = 1.3


def duffing_one_tone():
    """The study's own plant as a Benchmark: x1' = x2, x2' = -x1 - 0.1 x2 - x1^3 + u, u = w1."""
    import momentmatch as mm

    s = np.array([[0.0, DUFFING_OMEGA], [-DUFFING_OMEGA, 0.0]])
    generator = mm.SignalGenerator(lambda w: s @ w, lambda w: w[:1], [0.0, 1.0])
    system = mm.NonlinearSystem(lambda x, u: np.array([x[1], -x[0] - 0.1 * x[1] - x[0] ** 3 + u[0]]),
                                lambda x, u: x[:1], 2)
    period = 2 * np.pi / DUFFING_OMEGA
    return mm.Benchmark(name="duffing-one-tone", description="own plant of the on-line study", system=system,
                        generator=generator, delta=np.array([1.0, 0.0]), noise_variance=1e-4,
                        data_window=(300.0, 300.0 + 4 * period), n_samples=1500,
                        test_times=np.linspace(320.0, 330.0, 200), x0_variance=2.0)


def study_cases():
    """Per case: (name, benchmark, method, period, dt, t_end, window, the transient and the steady windows)."""
    import momentmatch as mm

    s2 = mm.benchmarks.get("s2")
    s1p = mm.benchmarks.get("s1-periodic")
    own = duffing_one_tone()
    t_s1 = s1p.generator.period()
    t_own = 2 * np.pi / DUFFING_OMEGA
    t_s2 = s2.generator.period()
    s2_windows = ((25.0, 75.0), (400.0, 450.0))
    return [
        ("s2", s2, "m1", t_s2, S2_DT, 450.0, 500, *s2_windows),
        ("s2, window 1500", s2, "m1", t_s2, S2_DT, 450.0, 1500, *s2_windows),
        ("s2, M2", s2, "m2", t_s2, S2_DT, 450.0, 500, *s2_windows),
        ("s1-periodic", s1p, "m1", t_s1, 5.0 / 1499, 2.0 + 19 * t_s1, 1500, (2.0, 7.0),
         (2.0 + 18 * t_s1, 7.0 + 18 * t_s1)),
        ("duffing-one-tone", own, "m1", t_own, 4 * t_own / 1499, 300.0 + 4 * t_own, 375, (10.0, 10.0 + 4 * t_own),
         (300.0, 300.0 + 4 * t_own)),
    ]


def _clean_output(benchmark, seed: int, times: np.ndarray) -> np.ndarray:
    """The noise-free output of run ``seed`` (its x0, drawn as ``stream_of`` draws it) at increasing ``times``."""
    import momentmatch as mm
    from momentmatch._checks import as_rng

    x0 = benchmark.sample_x0(as_rng("seed", seed))
    grid = np.union1d([0.0], times)
    y = mm.simulate(benchmark.system, benchmark.generator, grid, x0, **benchmark.solver).y[:, 0]
    return y[np.searchsorted(grid, times)]


def _converged_at(history: np.ndarray, t: float, tol: float, periods: int) -> bool:
    """Whether ``converged_`` held at time ``t``: the last ``periods`` significances before it all below ``tol``."""
    recent = history[history[:, 0] <= t][-periods:, 3]
    return len(recent) == periods and bool(np.all(recent < tol))


def converge(args) -> None:
    import json

    import momentmatch as mm
    from momentmatch.estimators.window import CONVERGENCE_PERIODS, CONVERGENCE_TOL
    from momentmatch.steady_state import steady_state

    warnings.simplefilter("ignore")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    done = set()
    if out.exists():
        done = {(r["case"], r["run"]) for r in map(json.loads, out.read_text().splitlines())}
    estimators = {"m1": mm.PolynomialMoment, "m2": mm.KernelMoment}
    for name, benchmark, method, period, dt, t_end, window, transient, steady in study_cases():
        for run in range(args.runs):
            if (name, run) in done:
                continue
            data = stream_of(benchmark, run, 0.0, t_end, dt)
            est = estimators[method](window=window, period=period)
            est.partial_fit(data)
            record = {"case": name, "run": run, "method": method, "window": window, "period": period,
                      "history": est.history_.tolist(), "best_params": est.best_params_}
            for label, (t0, t1) in (("transient", transient), ("steady", steady)):
                rows = (data.t >= t0) & (data.t <= t1)
                verdict = steady_state(data.t[rows], data.omega[rows], data.z[rows],
                                       np.zeros(int(rows.sum()), dtype=int)).verdict
                # The transient: the clean output less the one 40 periods on, at the same generator states.
                clean = _clean_output(benchmark, run, np.concatenate([data.t[rows], data.t[rows] + 40 * period]))
                gap = clean[:rows.sum()] - clean[rows.sum():]
                window_data = mm.Dataset(data.t[rows], data.omega[rows], data.z[rows])
                band = mm.PolynomialMoment().fit(window_data).predict(data.omega[rows], return_std=True)[1]
                checks = int(np.sum(est.history_[:, 0] <= t1))
                record[label] = {"window": [t0, t1], "batch": verdict,
                                 "converged": _converged_at(est.history_, t1, CONVERGENCE_TOL, CONVERGENCE_PERIODS),
                                 "checks": checks, "transient_rms": float(np.sqrt(np.mean(gap**2))),
                                 "band_rms": float(np.sqrt(np.mean(band**2))),
                                 "noise_std": float(np.sqrt(benchmark.noise_variance))}
            with out.open("a") as handle:
                handle.write(json.dumps(record) + "\n")
            print(name, run, record["transient"], record["steady"], flush=True)


def _first_convergence(history: np.ndarray, tol: float, periods: int) -> float:
    """The time at which ``converged_`` first turned true (NaN if it never did)."""
    for k in range(periods - 1, len(history)):
        if np.all(history[k + 1 - periods:k + 1, 3] < tol):
            return float(history[k, 0])
    return float("nan")


def table(args) -> None:
    """The convergence table of docs/design.md ("On-line estimation") from ``--out``'s records."""
    import json

    from momentmatch.estimators.window import CONVERGENCE_PERIODS, CONVERGENCE_TOL

    records = [json.loads(line) for line in Path(args.out).read_text().splitlines()]
    print("| case | window | runs | transient > band | batch test: transient / steady / unknown | on-line: "
          "not converged | batch misses | on-line misses | on-line false alarms |")
    print("| --- | --- | ---: | ---: | --- | ---: | ---: | ---: | ---: |")
    cases = list(dict.fromkeys(r["case"] for r in records))
    for case in cases:
        runs = [r for r in records if r["case"] == case]
        for label in ("transient", "steady"):
            rows = [r[label] for r in runs]
            matters = [w["transient_rms"] > w["band_rms"] for w in rows]
            verdicts = [w["batch"] for w in rows]
            counts = " / ".join(str(verdicts.count(v)) for v in ("transient", "steady", "unknown"))
            waiting = [not w["converged"] for w in rows]
            batch_miss = sum(m and v == "steady" for m, v in zip(matters, verdicts))
            online_miss = sum(m and not w for m, w in zip(matters, waiting))
            false_alarm = sum((not m) and w for m, w in zip(matters, waiting))
            t0, t1 = rows[0]["window"]
            print(f"| {case} | {label} [{t0:.4g}, {t1:.4g}] | {len(rows)} | {sum(matters)} | {counts} | "
                  f"{sum(waiting)} | {batch_miss} | {online_miss} | {false_alarm} |")
    print()
    print("| case | method, window | converged_ first true at t (median [IQR] of runs) | never |")
    print("| --- | --- | --- | ---: |")
    for case in cases:
        runs = [r for r in records if r["case"] == case]
        times = np.array([_first_convergence(np.array(r["history"]).reshape(-1, 4), CONVERGENCE_TOL,
                                              CONVERGENCE_PERIODS) for r in runs])
        found = times[np.isfinite(times)]
        spread = (f"{np.median(found):.1f} [{np.percentile(found, 25):.1f}, {np.percentile(found, 75):.1f}]"
                  if found.size else "-")
        print(f"| {case} | {runs[0]['method'].upper()}, {runs[0]['window']} | {spread} | "
              f"{int(np.sum(~np.isfinite(times)))} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    timing = commands.add_parser("cost", help="time per single-sample call against a refit of the window")
    timing.add_argument("--repeats", type=int, default=5)
    timing.set_defaults(run=cost)
    study = commands.add_parser("converge", help="converged_ against the batch steady-state test")
    study.add_argument("--runs", type=int, default=21)
    study.add_argument("--out", default="results/online/converge.jsonl")
    study.set_defaults(run=converge)
    summary = commands.add_parser("table", help="the convergence table from the records of converge")
    summary.add_argument("--out", default="results/online/converge.jsonl")
    summary.set_defaults(run=table)
    args = parser.parse_args()
    args.run(args)


if __name__ == "__main__":
    main()
