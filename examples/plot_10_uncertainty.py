"""
How wrong can the reduced model be? Uncertainty bands
=====================================================

``predict(omega, return_std=True)`` gives, beside the estimate ``W_hat(w)``, its
standard deviation as an estimate of the plant's ``W(w)``; ``W_hat +- 1.96 std`` is
the nominal 95% band. M1's band is the least-squares prediction covariance, with
BIC's truncation bias, M2's
the posterior of the Gaussian process whose mean it is, and M3's the spread of
the networks of its nine splits, times a factor calibrated on other runs
(docs/design.md, "Uncertainty bands"). Here are the three on one run of S2: on the
orbit the data went round, and on a wider orbit of the same generator, which the
data never visited.
"""

import warnings

import matplotlib.pyplot as plt
import numpy as np

import momentmatch as mm

mm.runtime.configure()

b = mm.benchmarks.get("s2")
run = b.sample_run(0)
estimators = {
    "M1": mm.PolynomialMoment(),
    "M2": mm.KernelMoment(),
    "M3": mm.NeuralMoment("gelu", search=mm.FastSearch(), seed=0),
}
for est in estimators.values():
    est.fit(run.data)

# %%
# Beyond the data: the generator started at (1, 1.4) instead of (1, 1) runs round a
# wider orbit of the Lotka-Volterra generator; the plant driven by it settles to
# ``W`` along that orbit too, which is the truth the bands are held against.
wider = mm.SignalGenerator(b.generator.s, b.generator.l, np.array([1.0, 1.4]))
beyond = mm.simulate(b.system, wider, np.linspace(600.0, 660.0, 1500), **b.solver)
cases = {"on the data's orbit": run.test.at(run.test.t <= 660.0), "a wider orbit": beyond}

fig, axes = plt.subplots(len(estimators), 2, figsize=(10, 7), sharex=True)
for (name, est), row in zip(estimators.items(), axes):
    for (where, truth), ax in zip(cases.items(), row):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", mm.ExtrapolationWarning)  # beyond the data, on purpose
            mean, std = est.predict(truth.omega, return_std=True)
        y = truth.y.reshape(mean.shape)
        inside = np.mean(np.abs(y - mean) <= 1.96 * std)
        print(f"{name}, {where}: {100 * inside:.0f}% of the states in the 95% band, "
              f"median std {np.median(std):.3g}, median |error| {np.median(np.abs(y - mean)):.3g}")
        ax.fill_between(truth.t, mean[:, 0] - 1.96 * std[:, 0], mean[:, 0] + 1.96 * std[:, 0], color="C0",
                        alpha=0.3, lw=0, label="95% band")
        ax.plot(truth.t, mean[:, 0], color="C0", lw=1, label=f"{name}")
        ax.plot(truth.t, y[:, 0], "k--", lw=0.8, label="W (system)")
        ax.set_title(f"{name}, {where}: {100 * inside:.0f}% inside", fontsize=9)
    row[0].legend(loc="upper right", fontsize=7)
for ax in axes[-1]:
    ax.set_xlabel("t [s]")
fig.tight_layout()
plt.show()

# %%
# On the data's orbit the bands are narrow and hold the truth at about the nominal
# share (docs/uncertainty.md measures it over 21 runs of five benchmarks). On the
# wider orbit, M2's band opens towards its prior, the honest answer to a state it
# has no data near. M1's polynomial extrapolates wildly, and its band grows with
# it, but not quite as far as its error. M3's networks agree with each other there
# more than with the plant, so their band misses a share of the states.
