"""The bands we measured and did not keep (docs/design.md and docs/uncertainty.md, "Uncertainty bands").

    python bench/uncertainty_alternatives.py m1 --runs 21
    python bench/uncertainty_alternatives.py m2 --runs 21
    python bench/uncertainty_alternatives.py m3 --runs 2
    python bench/uncertainty_alternatives.py transient

``m1``: M1's band on study seed 2's runs of ``rl-ladder-100`` and ``duffing-two-tone``,
against the gap to a larger fit that counts BIC's truncation bias: to a fit of
degree d + 1 or of degree 5 on every monomial (lstsq's minimum norm), the gap
squared added (conservative) or less its expected variance and clipped at 0
(unbiased). The median coverage of the 21 runs. The kept band (the gap to the fit
on every kept monomial) is the study's, ``bench/uncertainty_study.py``.

``m2``: M2's band with three estimates of the prior variance ``a^2`` at the chosen
sigma and gamma: marginal likelihood (kept), the cross-validation's held-out MSE over
``N gamma``, and Sundararajan and Keerthi's leave-one-out estimate
``mean(c_i^2 / [(K + N gamma I)^-1]_ii)``. The mean coverage of the runs
(KernelMoment's default seed, not the study's).

``m3``: calibrating M3's spread factor on the fit's own validation data, on s2 runs
0 and 1 and ``duffing-two-tone`` run 0 (``sample_run(seed)``): the noise-subtracted
held-out MSE (noise from nearest-neighbour differences) and the noise-cancelling
cross-products of neighbouring held-out residuals, against the factor the test
window needed (RMS error over RMS spread).

``transient``: on s1-periodic's run of seed 0, the RMS error of M1 and M2 fitted on
the noisy data and on the noise-free output of the same window, and the median std.
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np
from scipy.linalg import solve_triangular
from scipy.spatial import cKDTree

import momentmatch as mm
from momentmatch.estimators.kernel import pivoted_low_rank_factor, vanishing_gaussian_kernel
from momentmatch.estimators.neural.bagging import SPREAD_FACTOR, validation_split
from momentmatch.estimators.polynomial import polynomial_features
from momentmatch.study.runner import run_seed


def _coverage(y, mean, std) -> float:
    return float(np.mean(np.abs(y - mean) <= 1.96 * std))


def m1(args) -> None:
    for bench in ("rl-ladder-100", "duffing-two-tone"):
        b = mm.benchmarks.get(bench)
        shares: dict[str, list[float]] = {}
        for run in range(args.runs):
            data, test, _ = b.sample_run(run_seed(2, bench, run))
            est = mm.PolynomialMoment().fit(data)
            y = np.asarray(test.y).reshape(len(test.t), -1)
            mean, std = est.predict(test.omega, return_std=True, check_extrapolation=False)
            phi = polynomial_features(test.omega / est.input_scale_, est.exponents_)
            ls = np.sqrt(np.sum((phi @ est.covariance_factor_) ** 2, axis=1)[:, None] * est.noise_variance_)
            shares.setdefault("LS covariance alone", []).append(_coverage(y, mean, ls))
            for label, degree in (("d + 1", est.degree_ + 1), ("5", 5)):
                if est.degree_ >= degree:
                    continue
                larger = mm.PolynomialMoment(degree=degree, selection=None).fit(data)
                m_up, s_up = larger.predict(test.omega, return_std=True, check_extrapolation=False)
                gap = (mean - m_up) ** 2
                shares.setdefault(f"gap to degree {label}, conservative", []).append(
                    _coverage(y, mean, np.sqrt(ls**2 + gap)))
                shares.setdefault(f"gap to degree {label}, unbiased and clipped", []).append(
                    _coverage(y, mean, np.sqrt(ls**2 + np.maximum(gap - np.maximum(s_up**2 - ls**2, 0), 0))))
        for label, values in shares.items():
            print(f"{bench}: {label}: median {np.median(values):.3f} over {len(values)} runs", flush=True)


def m2(args) -> None:
    for bench in ("s2", "rl-ladder-100", "duffing-two-tone"):
        b = mm.benchmarks.get(bench)
        shares: dict[str, list[float]] = {"marginal likelihood": [], "held-out MSE": [], "leave-one-out": []}
        for run in range(args.runs):
            data, test, _ = b.sample_run(run_seed(2, bench, run))
            est = mm.KernelMoment().fit(data)
            y = np.asarray(test.y).reshape(len(test.t), -1)
            mean, std = est.predict(test.omega, return_std=True, check_extrapolation=False)
            _, _, posterior = est._std_cache
            lam = est.n_samples_ * est.gamma_
            factor, _ = pivoted_low_rank_factor(vanishing_gaussian_kernel(est.centers_, est.centers_, est.sigma_))
            shrunk = solve_triangular(posterior, factor.T, lower=True)
            inverse_diagonal = (1.0 - np.sum(shrunk**2, axis=0)) / lam  # diag (F F^T + lam I)^-1
            i, j = est.cv_results_["best_index"]
            unit = std / np.sqrt(est.prior_variance_)
            for label, a2 in (("marginal likelihood", est.prior_variance_),
                              ("held-out MSE", np.array([est.cv_results_["mean_mse"][i, j] / lam])),
                              ("leave-one-out", np.mean(est.coef_**2 / inverse_diagonal[:, None], axis=0))):
                shares[label].append(_coverage(y, mean, unit * np.sqrt(a2)))
        for label, values in shares.items():
            print(f"{bench}: a^2 by {label}: mean coverage {np.mean(values):.3f} over {len(values)} runs", flush=True)


def m3(args) -> None:
    for bench, seeds in (("s2", range(args.runs)), ("duffing-two-tone", range(1))):
        b = mm.benchmarks.get(bench)
        for seed in seeds:
            data, test, _ = b.sample_run(seed)
            est = mm.NeuralMoment("gelu", search=mm.FastSearch(n_trainings=45)).fit(data)
            y = np.asarray(test.y).reshape(len(test.t), -1)
            mean, std = est.predict(test.omega, return_std=True, check_extrapolation=False)
            needed = np.sqrt(np.mean((y - mean) ** 2) / np.mean((std / SPREAD_FACTOR) ** 2))
            q, z = data.q / est.input_scale_, np.asarray(data.z).reshape(len(data.q), -1)
            _, nearest = cKDTree(q).query(q, k=2)
            noise = np.mean((z - z[nearest[:, 1]]) ** 2) / 2  # the differences of neighbours: noise alone
            _, val = validation_split(len(q), est.val_fraction, est.seed)
            m_val, s_val = est.predict(data.omega[val], return_std=True, check_extrapolation=False)
            spread2 = np.mean((s_val / SPREAD_FACTOR) ** 2)
            residual = z[val] - m_val
            subtracted = np.sqrt(max(np.mean(residual**2) - noise, 0.0) / spread2)
            _, neighbours = cKDTree(q[val]).query(q[val], k=11)
            cross = np.mean(residual[:, None, :] * residual[neighbours[:, 1:]])  # white noise cancels
            products = np.sqrt(max(cross, 0.0) / spread2)
            print(f"{bench} seed {seed}: needed {needed:.2f}; noise-subtracted {subtracted:.2f}; "
                  f"cross-products {products:.2f}", flush=True)


def transient(args) -> None:
    b = mm.benchmarks.get("s1-periodic")
    run = b.sample_run(0)
    y = np.asarray(run.test.y).reshape(len(run.test.t), -1)
    clean = mm.Dataset(run.data.t, run.data.omega, np.asarray(run.clean.y).reshape(len(run.data.t), -1),
                       generator=run.data.generator)
    for name, make in (("M1", mm.PolynomialMoment), ("M2", lambda: mm.KernelMoment(n_repeats=1))):
        noisy, noise_free = make().fit(run.data), make().fit(clean)
        mean, std = noisy.predict(run.test.omega, return_std=True, check_extrapolation=False)
        rms = np.sqrt(np.mean((y - noise_free.predict(run.test.omega, check_extrapolation=False)) ** 2))
        print(f"{name}: RMS error {np.sqrt(np.mean((y - mean) ** 2)):.2e} fitted on the data, {rms:.2e} on the "
              f"noise-free output; median std {np.median(std):.2e}; steady state "
              f"{noisy.steady_state_['verdict']}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    for name, runs in (("m1", 21), ("m2", 21), ("m3", 2), ("transient", 0)):
        sub.add_parser(name).add_argument("--runs", type=int, default=runs)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    {"m1": m1, "m2": m2, "m3": m3, "transient": transient}[args.command](args)


if __name__ == "__main__":
    main()
