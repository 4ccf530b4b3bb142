"""The fast tuner's Fit and cost curve, and the remedies for over-fitting the validation split.

On s2 and s1-periodic, Monte Carlo runs that no other measurement uses (run r has
seed r): the defaults are chosen on runs 101-120 and judged on runs 121-140 (the
screening's on runs 141-160, ``--set judge2``). Each
(benchmark, activation, run) is one fresh process that fits M1 and M2, then runs
the fast tuner once at the largest budget and keeps every training. On CPU each
training is its own compiled call, and the search asks its waves in the same
order whatever the total, so the first B trainings of that search are the search
at budget B (``--check-prefix`` confirms it on one run). From them:

  single     the paper's choice (15)-(16): the lowest validation MSE;
  ens-k      the mean of the k trainings of lowest validation MSE (remedy a);
  refit-k    those k configurations trained again on all the data (training and
             validation) for their best epoch counts, and averaged (remedy b);
  split2     the finalist of lowest mean validation MSE over the first split and
             a second one, its first-split network (remedy c);
  bag-k      the k finalists trained on both splits, the 2k networks averaged (remedy c).

``--bagging`` measures the k finalists trained on S splits in all (bag-kxS: the
search's own, and S - 1 more random splits, each twin with an initial draw of its
own), averaged, at budgets 54 and 81 (``NeuralMoment(ensemble=k, splits=S)``).

``--timing-pair A B`` times fits of two parameter sets on the same runs, one after
the other run by run (the order alternating), after a warm-up that fills the
compilation cache for both: the cost of a change as a ratio against its baseline on
the same machine at the same time.

``--judge`` fits ``NeuralMoment(tuner="fast")`` with its defaults (or ``--params``),
GeLU and tanh, with M1 and M2, one timed fit per process; the first fit of each
series runs cold (no persistent compilation cache), the others warm. ``--timing``
times fits at each budget the same way. Every record is appended to a JSON-lines
store, so the script resumes where it stopped; ``--report`` prints the tables.

    python bench/tuner_curve.py [--set choose|judge|protocol] [--benchmarks s2 s1-periodic] [--max-fits N] [--report]
    python bench/tuner_curve.py --bagging [--set choose] [--report]
    python bench/tuner_curve.py --judge [--set judge|protocol] [--activations gelu tanh] [--params JSON] [--report]
    python bench/tuner_curve.py --timing [--runs 101 102 103 104] [--budgets 27 54 81 162 336]
    python bench/tuner_curve.py --timing-pair '{"ema_decay": 0.0}' '{"ema_decay": 0.9}' [--runs ...] [--report]
    python bench/tuner_curve.py --check-prefix s2 131 81
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _store import append_record, median_iqr, read_records  # noqa: E402
DEFAULT_STORE = HERE / "results" / "tuner_curve.jsonl"

#: Trainings started: the points of the curve.
BUDGETS = (27, 54, 81, 162, 336)
#: Members of an ensemble.
ENSEMBLES = (1, 3, 5, 10)
#: Budgets at which the remedies that train again (refit, second split) are measured.
REMEDY_BUDGETS = (27, 54, 81, 162)
#: The curve and the bagging pass were measured before the trainer averaged its weights: their
#: stores keep that meaning (``docs/design.md``, "Averaging the weights", has the averaged choice).
LAST_ITERATE = {"ema_decay": 0.0}
#: What ``--timing`` times by default: the search alone, its single best kept (the curve's points).
SEARCH_ONLY = {"ensemble": 1, "splits": 1}
#: The run sets: choose the defaults on one, judge them on another; runs 1-6 have the paper protocol's fits.
#: judge2 judges the screening (chosen on choose), as judge had judged the defaults before it.
RUN_SETS = {"choose": range(101, 121), "judge": range(121, 141), "judge2": range(141, 161), "protocol": range(1, 7)}


class _KeepingSearch:
    """A NeuralMoment subclass factory: the fitted estimator also keeps its inputs and every training."""

    @staticmethod
    def make(**params):
        import momentmatch as mm

        class Keeping(mm.NeuralMoment):
            def _fit(self, q, z, params):
                self.kept_q_, self.kept_z_ = q, z
                super()._fit(q, z, params)

            def _choose(self, q, z, results, trainer, params):
                self.kept_results_, self.kept_trainer_ = results, trainer
                super()._choose(q, z, results, trainer, params)

        return Keeping(**params)


def _unpadded(weights, config, d_in, d_out):
    true = config.widths(d_in, d_out)
    return [np.asarray(weights[l][: true[l + 1], : true[l]], dtype=float) for l in range(len(true) - 1)]


def _mean_output(members, q, activation: str) -> np.ndarray:
    """The ensemble's estimate at ``q``: the mean of its networks' outputs (as ``NeuralMoment.predict``)."""
    from momentmatch.estimators.neural.network import forward

    return np.mean([forward(w, q, activation) for w in members], axis=0)


def _ensemble_fit(y, members, q, activation: str) -> float:
    """The Fit index (17) of the ensemble ``members`` against ``y`` at the scaled inputs ``q``."""
    import momentmatch as mm

    return float(mm.fit_index(y, _mean_output(members, q, activation)))


def _ranked_results(results):
    return [results[i] for i in _ranked(results)]


def _ranked(results):
    """Indices of the finite trainings by validation MSE, ties to the one started first."""
    return sorted((i for i, r in enumerate(results) if math.isfinite(r.val_mse)), key=lambda i: (results[i].val_mse, i))


def curve_record(benchmark: str, activation: str, run: int) -> dict:
    """One process: M1, M2, and the fast tuner's curve with every remedy on ``sample_run(run)``."""
    import momentmatch as mm
    from momentmatch.estimators.neural.bagging import validation_split
    from momentmatch.estimators.neural.trainer import BatchedTrainer
    from momentmatch.seeds import derive_seed

    mm.runtime.configure()
    bench = mm.benchmarks.get(benchmark)
    data, test, _ = bench.sample_run(run)
    record = {"benchmark": benchmark, "activation": activation, "run": run, "cores": os.cpu_count()}
    for name, est in (("m1", mm.PolynomialMoment()), ("m2", mm.KernelMoment())):
        start = time.perf_counter()
        est.fit(data)
        record[f"{name}_seconds"] = time.perf_counter() - start
        record[f"{name}_fit"] = mm.fit_index(test.y, est.predict(test.omega))

    est = _KeepingSearch.make(tuner="fast", n_trainings=max(BUDGETS), activation=activation, seed=run, ensemble=1,
                              splits=1, **LAST_ITERATE)
    start = time.perf_counter()
    est.fit(data)
    record["search_seconds"] = time.perf_counter() - start
    results, trainer, q, z = est.kept_results_, est.kept_trainer_, est.kept_q_, est.kept_z_
    q_test = est._scaled_input(test.omega)
    d_in, d_out = q.shape[1], z.shape[1]

    def fit_of(weight_lists) -> float:
        return _ensemble_fit(test.y, weight_lists, q_test, activation)

    train, val = validation_split(len(q), est.val_fraction, run)
    train2, val2 = validation_split(len(q), est.val_fraction, derive_seed(run, 2))
    n_batches_all = -(-len(q) // trainer.batch_size)
    # Same epochs of K_max as the search, on all the data (and so the same compiled loop length).
    refitter = BatchedTrainer(q, z, q[val], z[val], activation, trainer.n_epochs * n_batches_all, trainer.batch_size)
    splitter = BatchedTrainer(q[train2], z[train2], q[val2], z[val2], activation, trainer.iterations, trainer.batch_size)
    refits, seconds = {}, {}

    def refit(i):
        if i not in refits:
            state = refitter.advance(refitter.start([results[i].config]), results[i].best_epoch)[0]
            refits[i] = (_unpadded(state.weights, results[i].config, d_in, d_out),
                         results[i].best_epoch * n_batches_all)
        return refits[i]

    split2 = {}

    def second(i):
        if i not in split2:
            r = splitter.train([results[i].config])[0]
            split2[i] = (r.weights, r.val_mse, r.iterations)
        return split2[i]

    curve = {}
    for budget in BUDGETS:
        prefix = results[:budget]
        ranked = _ranked(prefix)
        point = {"val_mse": prefix[ranked[0]].val_mse, "iterations": int(sum(r.iterations for r in prefix)),
                 "best_epoch": prefix[ranked[0]].best_epoch, "hyperparameters": vars(prefix[ranked[0]].config)}
        for k in ENSEMBLES:
            members = ranked[:k]
            point[f"ens-{k}"] = fit_of([prefix[i].weights for i in members])
            point[f"ens-{k}_val_mse"] = float(np.mean(np.sum(
                (_mean_output([prefix[i].weights for i in members], q[val], activation) - z[val]) ** 2,
                axis=1)))
        if budget in REMEDY_BUDGETS:
            t0 = time.perf_counter()
            for k in ENSEMBLES:
                done = [refit(i) for i in ranked[:k]]
                point[f"refit-{k}"] = fit_of([w for w, _ in done])
                point[f"refit-{k}_iterations"] = int(sum(it for _, it in done))
            t1 = time.perf_counter()
            for k in ENSEMBLES[1:]:
                finalists = ranked[:k]
                twins = [second(i) for i in finalists]
                score = [0.5 * (math.log10(prefix[i].val_mse) + math.log10(t[1])) if math.isfinite(t[1]) else math.inf
                         for i, t in zip(finalists, twins)]
                point[f"split2-{k}"] = fit_of([prefix[finalists[int(np.argmin(score))]].weights])
                point[f"bag-{k}"] = fit_of([prefix[i].weights for i in finalists] + [t[0] for t in twins])
                point[f"split2-{k}_iterations"] = int(sum(t[2] for t in twins))
            seconds[budget] = {"refit": t1 - t0, "split2": time.perf_counter() - t1}
        curve[str(budget)] = point
    record.update(curve=curve, remedy_seconds=seconds, finished_at=time.time())
    return record


#: The bagging pass (``--bagging``): budgets, finalists k, and splits S in all (the search's own and S - 1 more).
BAG_BUDGETS, BAG_FINALISTS, BAG_SPLITS = (54, 81), (1, 2, 3, 5), (2, 3, 4, 5)


def bagging_record(benchmark: str, activation: str, run: int, twin_epochs: str) -> dict:
    """The k finalists of the search, each trained again on S - 1 more random splits with a seed of its own.

    ``bag-{k}x{S}`` averages the k x S networks: the finalists' own and their twins
    (:func:`momentmatch.estimators.neural.bagging.train_on_splits`), each twin
    early-stopped on its own split's validation set, but for twins that failed to
    train (``twin_trained``); ``-all`` keeps those. ``twin_epochs`` is "full" (K_max,
    as ``NeuralMoment`` trains them) or "best" (the finalist's best epoch; it lost).
    """
    import momentmatch as mm
    from momentmatch.estimators.neural import bagging
    from momentmatch.estimators.neural.network import forward
    from momentmatch.estimators.neural.trainer import BatchedTrainer

    mm.runtime.configure()
    data, test, _ = mm.benchmarks.get(benchmark).sample_run(run)
    est = _KeepingSearch.make(tuner="fast", n_trainings=max(BAG_BUDGETS), activation=activation, seed=run, ensemble=1,
                              splits=1, **LAST_ITERATE)
    start = time.perf_counter()
    est.fit(data)
    record = {"benchmark": benchmark, "activation": activation, "run": run, "cores": os.cpu_count(),
              "search_seconds": time.perf_counter() - start, "twin_epochs": twin_epochs}
    results, trainer, q, z = est.kept_results_, est.kept_trainer_, est.kept_q_, est.kept_z_
    q_test = est._scaled_input(test.omega)

    def make_trainer(x_train, y_train, x_val, y_val):
        return BatchedTrainer(x_train, y_train, x_val, y_val, activation, est.max_iter, est.batch_size, n_threads=1,
                              ema_decay=est.ema_decay_)

    for budget in BAG_BUDGETS:
        prefix = results[:budget]
        finalists = [prefix[i] for i in _ranked(prefix)[:max(BAG_FINALISTS)]]
        epochs = [r.best_epoch if twin_epochs == "best" else trainer.n_epochs for r in finalists]
        t0 = time.perf_counter()
        twins = bagging.train_on_splits(make_trainer, q, z, [r.config for r in finalists], epochs, max(BAG_SPLITS),
                                        est.val_fraction, run, trainer.n_threads)
        point = {"iterations": int(sum(r.iterations for r in prefix)), "twin_seconds": time.perf_counter() - t0,
                 "single": float(mm.fit_index(test.y, forward(finalists[0].weights, q_test, activation)))}
        for k in BAG_FINALISTS:
            for n_splits in BAG_SPLITS:
                pairs = [(f, t) for f, its in zip(finalists[:k], twins[:k]) for t in its[:n_splits - 1]]
                for suffix, kept in (("", [t.weights for f, t in pairs if bagging.twin_trained(t, f)]),
                                     ("-all", [t.weights for _, t in pairs])):
                    members = [f.weights for f in finalists[:k]] + kept
                    point[f"bag-{k}x{n_splits}{suffix}"] = _ensemble_fit(test.y, members, q_test, activation)
                point[f"bag-{k}x{n_splits}_left_out"] = len(pairs) - len(kept)
                point[f"bag-{k}x{n_splits}_iterations"] = int(sum(t.iterations for _, t in pairs))
        record[str(budget)] = point
    record["finished_at"] = time.time()
    return record


def judge_record(benchmark: str, activation: str, run: int, cold: bool, params: dict) -> dict:
    """One timed fit of ``NeuralMoment(tuner="fast", **params)`` (the defaults when ``params`` is empty).

    With its M1 and M2 for GeLU, and, from the same fit, what its first finalist's own
    network of the search alone would give, and the search's best trainings alone
    (as many as ``ensemble``; before screening, these two were the same network).
    """
    import momentmatch as mm
    from momentmatch.estimators.neural import trainer

    mm.runtime.configure(jax_cache=False if cold else None)
    data, test, _ = mm.benchmarks.get(benchmark).sample_run(run)
    record = {"benchmark": benchmark, "activation": activation, "run": run, "cold": cold, "params": params,
              "cores": os.cpu_count()}
    if activation == "gelu":
        for name, est in (("m1", mm.PolynomialMoment()), ("m2", mm.KernelMoment())):
            start = time.perf_counter()
            est.fit(data)
            record[f"{name}_seconds"] = time.perf_counter() - start
            record[f"{name}_fit"] = mm.fit_index(test.y, est.predict(test.omega))
    est = _KeepingSearch.make(tuner="fast", activation=activation, seed=run, **params)
    record["load_before"] = os.getloadavg()[0]
    start = time.perf_counter()
    est.fit(data)
    record["wall_seconds"] = time.perf_counter() - start
    record["load_after"] = os.getloadavg()[0]
    record["programs"], record["compile_seconds"] = trainer.compilation_summary()
    record["fit"] = mm.fit_index(test.y, est.predict(test.omega))
    q_test = est._scaled_input(test.omega)

    def fit_of(members):
        return _ensemble_fit(test.y, members, q_test, activation)

    # The first finalist's own network of the search (with screening, not always the search's best).
    record["single_fit"] = fit_of([est.weights_])
    # The search's ensemble_ trainings of lowest validation MSE, each alone on the first split, averaged.
    record["first_split_fit"] = fit_of([r.weights for r in _ranked_results(est.kept_results_)[:est.ensemble_]])
    record.update(best_params=est.best_params_, members=len(est.members_), val_mse=est.val_mse_,
                  iterations=int(sum(t["iterations"] for t in est.trials_)), finished_at=time.time())
    return record


def run_judge(store: Path, runs, benchmarks, activations, params) -> None:
    """Fit every missing (activation, benchmark, run); the first fit of each series runs cold."""
    have = {(r["benchmark"], r["activation"], r["run"]) for r in read_records(store) if r["params"] == params}
    for activation in activations:
        for benchmark in benchmarks:
            series = [r for r in runs if (benchmark, activation, r) not in have]
            for run in series:
                cold = not any(b == benchmark and a == activation for b, a, _ in have)
                record = _child("--judge-one", benchmark, activation, run, json.dumps(params),
                                *(["--cold"] if cold else []))
                append_record(store, record)
                have.add((benchmark, activation, run))
                print(f"{benchmark} {activation} run {run} {'cold' if cold else 'warm'}: Fit {record['fit']:.4f} "
                      f"(M2 {record.get('m2_fit', float('nan')):.4f}) in {record['wall_seconds']:.1f} s", flush=True)


def report_judge(store: Path, runs, benchmarks, activations, params) -> None:
    records = [r for r in read_records(store) if r["run"] in runs and r["params"] == params]
    m12 = {(r["benchmark"], r["run"]): r for r in records if r["activation"] == "gelu"}
    for activation in activations:
        for benchmark in benchmarks:
            mine = sorted((r for r in records if r["benchmark"] == benchmark and r["activation"] == activation
                           and (benchmark, r["run"]) in m12), key=lambda r: r["run"])
            if not mine:
                continue
            m2 = np.array([m12[benchmark, r["run"]]["m2_fit"] for r in mine])
            m1 = np.array([m12[benchmark, r["run"]]["m1_fit"] for r in mine])
            fit = np.array([r["fit"] for r in mine])
            warm = [r["wall_seconds"] for r in mine if not r["cold"]]
            cold = [r["wall_seconds"] for r in mine if r["cold"]]
            print(f"\n{benchmark}, {activation}, {params or 'defaults'}, runs {mine[0]['run']}-{mine[-1]['run']} "
                  f"({len(mine)}), {mine[0]['members']} networks, {mine[0]['best_params']['ensemble']} x {mine[0]['best_params']['splits']}:")
            print(f"  M1 {median_iqr(m1)}   M2 {median_iqr(m2)}")
            for label, values in (("M3/M4", fit), ("its finalist alone", [r["single_fit"] for r in mine]),
                                  ("its search's best", [r["first_split_fit"] for r in mine])):
                values = np.asarray(values)
                print(f"  {label:16s} {median_iqr(values)}; median - M2 median {np.median(values) - np.median(m2):+.4f}; "
                      f"median of (it - M2) {np.median(values - m2):+.4f}; above M2 in {int(np.sum(values > m2))}/"
                      f"{len(values)}")
            print(f"  wall: warm median {np.median(warm) if warm else float('nan'):.1f} s over {len(warm)}, "
                  f"cold {', '.join(f'{c:.1f}' for c in cold)} s; iterations {int(np.median([r['iterations'] for r in mine]))}")


def check_prefix(benchmark: str, run: int, budget: int) -> None:
    """The search at ``budget`` gives the first ``budget`` trainings of the largest search, bit for bit."""
    import momentmatch as mm

    mm.runtime.configure()
    data = mm.benchmarks.get(benchmark).sample_run(run).data
    small = mm.NeuralMoment(tuner="fast", n_trainings=budget, seed=run, **SEARCH_ONLY).fit(data)
    large = mm.NeuralMoment(tuner="fast", n_trainings=max(BUDGETS), seed=run, **SEARCH_ONLY).fit(data)
    same = small.trials_ == large.trials_[:budget]
    print(f"{benchmark} run {run}: the {budget} trainings of n_trainings={budget} "
          f"{'equal' if same else 'DIFFER from'} the first {budget} of n_trainings={max(BUDGETS)}")


def timing_record(benchmark: str, activation: str, run: int, budget: int, cold: bool, params: dict) -> dict:
    """One timed fit in this process."""
    import momentmatch as mm
    from momentmatch.estimators.neural import trainer

    mm.runtime.configure(jax_cache=False if cold else None)
    data, test, _ = mm.benchmarks.get(benchmark).sample_run(run)
    # A parameter set that names its own n_trainings (a timing pair's) overrides the budget.
    budget = params.get("n_trainings", budget)
    est = mm.NeuralMoment(**{"tuner": "fast", "n_trainings": budget, "activation": activation, "seed": run, **params})
    load_before = os.getloadavg()[0]
    start = time.perf_counter()
    est.fit(data)
    wall = time.perf_counter() - start
    programs, compile_seconds = trainer.compilation_summary()
    return {"benchmark": benchmark, "activation": activation, "run": run, "budget": budget, "cold": cold,
            "params": params, "wall_seconds": wall, "compile_seconds": compile_seconds, "programs": programs,
            "fit": mm.fit_index(test.y, est.predict(test.omega)), "load_before": load_before,
            "load_after": os.getloadavg()[0], "cores": os.cpu_count(), "finished_at": time.time()}


def _child(*args) -> dict:
    out = subprocess.run([sys.executable, __file__, *map(str, args)], check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def run_missing(store: Path, runs, benchmarks, activations, max_fits) -> None:
    have = {(r["benchmark"], r["activation"], r["run"]) for r in read_records(store) if "curve" in r}
    todo = [(b, a, r) for r in runs for a in activations for b in benchmarks if (b, a, r) not in have]
    for n, (benchmark, activation, run) in enumerate(todo[:max_fits]):
        print(f"[{n + 1}/{len(todo)}] {benchmark} {activation} run {run} ...", flush=True)
        record = _child("--one", benchmark, activation, run)
        append_record(store, record)
        point = record["curve"]["81"]
        print(f"    M2 {record['m2_fit']:.4f}; B=81 single {point['ens-1']:.4f}, ens-5 {point['ens-5']:.4f}, "
              f"refit-5 {point['refit-5']:.4f}; search {record['search_seconds']:.0f} s", flush=True)


def run_bagging(store: Path, runs, benchmarks, activations, max_fits, twin_epochs: str) -> None:
    have = {(r["benchmark"], r["activation"], r["run"]) for r in read_records(store)
            if r.get("twin_epochs", "full") == twin_epochs}
    todo = [(b, a, r) for r in runs for a in activations for b in benchmarks if (b, a, r) not in have]
    for n, (benchmark, activation, run) in enumerate(todo[:max_fits]):
        record = _child("--bag-one", benchmark, activation, run, twin_epochs)
        append_record(store, record)
        print(f"[{n + 1}/{len(todo)}] {benchmark} {activation} run {run}: B=81 single {record['81']['single']:.4f}, "
              f"bag-3x3 {record['81']['bag-3x3']:.4f}", flush=True)


def report_bagging(store: Path, curve_store: Path, runs, benchmarks, activations, twin_epochs: str) -> None:
    m2 = {(r["benchmark"], r["activation"], r["run"]): r["m2_fit"] for r in read_records(curve_store) if "curve" in r}
    records = [r for r in read_records(store) if r["run"] in runs and r.get("twin_epochs", "full") == twin_epochs]
    for activation in activations:
        for benchmark in benchmarks:
            mine = sorted((r for r in records if r["benchmark"] == benchmark and r["activation"] == activation
                           and (benchmark, activation, r["run"]) in m2), key=lambda r: r["run"])
            if not mine:
                continue
            ref = np.array([m2[benchmark, activation, r["run"]] for r in mine])
            print(f"\n{benchmark}, {activation}, bagging with {twin_epochs} twin epochs, runs {mine[0]['run']}-{mine[-1]['run']} ({len(mine)}): "
                  f"M2 {median_iqr(ref)}")
            for budget in BAG_BUDGETS:
                for method in ["single"] + [f"bag-{k}x{n}{suffix}" for k in BAG_FINALISTS for n in BAG_SPLITS
                                            for suffix in ("", "-all")]:
                    fits = np.array([r[str(budget)][method] for r in mine])
                    its = int(np.median([r[str(budget)]["iterations"]
                                         + r[str(budget)].get(f"{method.removesuffix('-all')}_iterations", 0)
                                         for r in mine]))
                    print(f"  {budget:6d} {method:10s} {median_iqr(fits):26s} {np.median(fits - ref):+9.4f} "
                          f"{int(np.sum(fits > ref)):2d}/{len(fits):<2d} {its:10d}")


def run_timing(store: Path, runs, benchmarks, activations, budgets, params) -> None:
    """Warm and cold fits at each budget, one after another; the first of each series runs cold."""
    for activation in activations:
        for benchmark in benchmarks:
            for budget in budgets:
                for k, run in enumerate(runs):
                    record = _child("--time", benchmark, activation, run, budget, json.dumps(params),
                                    *(["--cold"] if k == 0 else []))
                    append_record(store, record)
                    print(f"{benchmark} {activation} B={budget} run {run} {'cold' if k == 0 else 'warm'}: "
                          f"{record['wall_seconds']:.1f} s, Fit {record['fit']:.4f}", flush=True)


#: Runs that warm the compilation cache before a timed pair; no other measurement depends on them.
WARM_UP_RUNS = (141, 142, 143)


def run_timing_pair(store: Path, runs, benchmark: str, activation: str, budget: int, pair: list[dict]) -> None:
    """Warm fits of both parameter sets on each run, one after the other; the order alternates by run."""
    for params in pair:  # every shape bucket either set meets is compiled once before the timed fits
        for run in WARM_UP_RUNS:
            _child("--time", benchmark, activation, run, budget, json.dumps(params))
    for k, run in enumerate(runs):
        for params in (pair if k % 2 == 0 else pair[::-1]):
            record = _child("--time", benchmark, activation, run, budget, json.dumps(params)) | {"pair": pair}
            append_record(store, record)
            print(f"{benchmark} {activation} run {run} {params}: {record['wall_seconds']:.1f} s, Fit {record['fit']:.4f}",
                  flush=True)


def report_timing_pair(store: Path, runs, benchmark: str, activation: str, pair: list[dict]) -> None:
    records = [r for r in read_records(store) if r.get("pair") == pair and r["run"] in runs and r["benchmark"] == benchmark
               and r["activation"] == activation]
    wall = {(json.dumps(r["params"], sort_keys=True), r["run"]): r["wall_seconds"] for r in records}
    keys = [json.dumps(p, sort_keys=True) for p in pair]
    both = sorted(run for run in runs if all((key, run) in wall for key in keys))
    if not both:
        return
    print(f"\n{benchmark}, {activation}, {len(both)} runs, warm fits in fresh processes, the order alternating:")
    for key in keys:
        print(f"  {key}: median {np.median([wall[key, run] for run in both]):.2f} s")
    ratios = [wall[keys[1], run] / wall[keys[0], run] for run in both]
    print(f"  the second / the first, per run: median {np.median(ratios):.3f} "
          f"[{np.percentile(ratios, 25):.3f}, {np.percentile(ratios, 75):.3f}]")


def report(store: Path, timing_store: Path, runs, benchmarks, activations) -> None:
    records = [r for r in read_records(store) if r["run"] in runs]
    timing = read_records(timing_store)
    for activation in activations:
        for benchmark in benchmarks:
            mine = sorted((r for r in records if r["benchmark"] == benchmark and r["activation"] == activation),
                          key=lambda r: r["run"])
            if not mine:
                continue
            m2 = np.array([r["m2_fit"] for r in mine])
            print(f"\n{benchmark}, {activation}, runs {mine[0]['run']}-{mine[-1]['run']} ({len(mine)}): "
                  f"M1 {median_iqr([r['m1_fit'] for r in mine])}, M2 {median_iqr(m2)}")
            print(f"  {'budget':>6s} {'method':10s} {'Fit median [IQR]':26s} {'M3-M2 med':>9s} {'wins':>5s} "
                  f"{'iterations':>10s} {'warm s':>7s} {'cold s':>7s}")
            for budget in BUDGETS:
                points = [r["curve"][str(budget)] for r in mine]
                times = [t for t in timing if t["benchmark"] == benchmark and t["activation"] == activation
                         and t["budget"] == budget and t["params"] == SEARCH_ONLY]
                warm = [t["wall_seconds"] for t in times if not t["cold"]]
                cold = [t["wall_seconds"] for t in times if t["cold"]]
                methods = [k for k in points[0] if k.split("-")[0] in ("ens", "refit", "split2", "bag")
                           and not k.endswith(("_val_mse", "_iterations"))]
                for method in methods:
                    fits = np.array([p[method] for p in points])
                    # bag-k trains the same second-split twins as split2-k.
                    extra = np.median([p.get(f"{method.replace('bag', 'split2')}_iterations", 0) for p in points])
                    its = np.median([p["iterations"] for p in points]) + extra
                    label = "single" if method == "ens-1" else method
                    print(f"  {budget:6d} {label:10s} {median_iqr(fits):26s} {np.median(fits - m2):+9.4f} "
                          f"{int(np.sum(fits > m2)):2d}/{len(fits):<2d} {its:10.0f} "
                          + (f"{np.median(warm):7.1f} {np.median(cold):7.1f}" if method == "ens-1" and warm and cold
                             else ""))
                print(f"  {budget:6d} {'val MSE':10s} {np.median([p['val_mse'] for p in points]):.4g} "
                      f"[{np.percentile([p['val_mse'] for p in points], 25):.4g}, "
                      f"{np.percentile([p['val_mse'] for p in points], 75):.4g}]")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--store", type=Path, default=DEFAULT_STORE)
    parser.add_argument("--timing-store", type=Path, default=HERE / "results" / "tuner_curve_timing.jsonl")
    parser.add_argument("--set", choices=list(RUN_SETS), default="choose")
    parser.add_argument("--benchmarks", nargs="+", default=["s2", "s1-periodic"])
    parser.add_argument("--activations", nargs="+", default=["gelu"])
    parser.add_argument("--max-fits", type=int, default=None)
    parser.add_argument("--report", action="store_true")
    parser.add_argument("--timing", action="store_true", help="time fits at each budget instead")
    parser.add_argument("--runs", nargs="+", type=int, default=[101, 102, 103, 104])
    parser.add_argument("--budgets", nargs="+", type=int, default=list(BUDGETS))
    parser.add_argument("--params", default=None,
                        help="JSON of further NeuralMoment parameters (--judge: none; --timing: SEARCH_ONLY)")
    parser.add_argument("--check-prefix", nargs=3, metavar=("BENCHMARK", "RUN", "BUDGET"))
    parser.add_argument("--timing-pair", nargs=2, metavar=("PARAMS_A", "PARAMS_B"),
                        help="time two parameter sets (JSON) against each other on the same runs")
    parser.add_argument("--bagging", action="store_true", help="the bagging pass instead of the curve")
    parser.add_argument("--bagging-store", type=Path, default=HERE / "results" / "tuner_curve_bagging.jsonl")
    parser.add_argument("--judge", action="store_true", help="fit with the estimator's defaults (or --params)")
    parser.add_argument("--judge-store", type=Path, default=HERE / "results" / "tuner_judge.jsonl")
    parser.add_argument("--one", nargs=3, help=argparse.SUPPRESS)
    parser.add_argument("--judge-one", nargs=4, help=argparse.SUPPRESS)
    parser.add_argument("--twin-epochs", choices=["full", "best"], default="full",
                        help="--bagging: twins train for K_max (the estimator's) or for their finalist's best epoch")
    parser.add_argument("--bag-one", nargs=4, help=argparse.SUPPRESS)
    parser.add_argument("--time", nargs=5, help=argparse.SUPPRESS)
    parser.add_argument("--cold", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        benchmark, activation, run = args.one
        print(json.dumps(curve_record(benchmark, activation, int(run)), sort_keys=True))
    elif args.judge_one:
        benchmark, activation, run, params = args.judge_one
        print(json.dumps(judge_record(benchmark, activation, int(run), args.cold, json.loads(params)), sort_keys=True))
    elif args.judge:
        params = json.loads(args.params or "{}")
        if not args.report:
            run_judge(args.judge_store, RUN_SETS[args.set], args.benchmarks, args.activations, params)
        report_judge(args.judge_store, RUN_SETS[args.set], args.benchmarks, args.activations, params)
    elif args.bag_one:
        benchmark, activation, run, twin_epochs = args.bag_one
        print(json.dumps(bagging_record(benchmark, activation, int(run), twin_epochs), sort_keys=True))
    elif args.bagging:
        if not args.report:
            run_bagging(args.bagging_store, RUN_SETS[args.set], args.benchmarks, args.activations, args.max_fits,
                        args.twin_epochs)
        report_bagging(args.bagging_store, args.store, RUN_SETS[args.set], args.benchmarks, args.activations,
                       args.twin_epochs)
    elif args.time:
        benchmark, activation, run, budget, params = args.time
        print(json.dumps(timing_record(benchmark, activation, int(run), int(budget), args.cold, json.loads(params)),
                         sort_keys=True))
    elif args.check_prefix:
        check_prefix(args.check_prefix[0], int(args.check_prefix[1]), int(args.check_prefix[2]))
    elif args.timing_pair:
        from momentmatch.estimators.neural.multifidelity import DEFAULT_TRAININGS

        pair = [json.loads(p) for p in args.timing_pair]
        for benchmark in args.benchmarks:
            if not args.report:
                run_timing_pair(args.timing_store, args.runs, benchmark, args.activations[0], DEFAULT_TRAININGS, pair)
            report_timing_pair(args.timing_store, args.runs, benchmark, args.activations[0], pair)
    elif args.timing:
        run_timing(args.timing_store, args.runs, args.benchmarks, args.activations, args.budgets,
                   SEARCH_ONLY if args.params is None else json.loads(args.params))
    else:
        if not args.report:
            run_missing(args.store, RUN_SETS[args.set], args.benchmarks, args.activations, args.max_fits)
        report(args.store, args.timing_store, RUN_SETS[args.set], args.benchmarks, args.activations)


if __name__ == "__main__":
    main()
