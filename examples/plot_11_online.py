"""
On-line: the moment while the plant's transient decays
======================================================

``partial_fit`` estimates the moment from the latest ``window`` samples as they
arrive, as Scarciotti and Astolfi's on-line method does: the estimate is always the
batch fit of that window, updated at each sample, not refitted. Here S2 runs from
``t = 0``, its initial state far from the steady state, and M1 follows it with a
window of 500 samples (17 s, a little over one period of the generator). Once a
period the estimator measures how much its estimate moved on fixed orbit points,
and how that compares with what the noise alone would move it (``history_``);
``converged_`` turns true once that significance has stayed below
``convergence_tol`` for ``convergence_periods`` periods (docs/design.md,
"On-line estimation").
"""

import matplotlib.pyplot as plt
import numpy as np

import momentmatch as mm

b = mm.benchmarks.get("s2")
run = b.sample_run(0)  # its test window, from t = 450 s, is the steady state the estimate is scored on
rng = np.random.default_rng(0)
t = np.arange(0.0, 200.0, 1 / 30)  # S2's data sampling, from the start
trajectory = mm.simulate(b.system, b.generator, t, b.sample_x0(rng), **b.solver)
stream = mm.Dataset.from_trajectory(trajectory, b.noise_variance, rng, b.generator)

period = b.generator.period()
est = mm.PolynomialMoment(window=500, period=period)  # its terms: those independent on the first full window
times, fits, converged_at = [], [], None
for start in range(0, stream.n_samples, 100):  # as a data-acquisition program delivers them: 100 at a time
    rows = slice(start, start + 100)
    est.partial_fit(stream.omega[rows], stream.z[rows], t=stream.t[rows])
    if est.__sklearn_is_fitted__():
        times.append(stream.t[rows][-1])
        fits.append(mm.fit_index(run.test.y, est.predict(run.test.omega, check_extrapolation=False)))
    if est.converged_ and converged_at is None:
        converged_at = stream.t[rows][-1]  # where momentmatch follow would stop and write the model
when = "never" if converged_at is None else f"at t = {converged_at:.1f} s"
print(f"period {period:.2f} s; converged {when}; the final Fit on the test window {fits[-1]:.4f}")

# %%
# Top: the measured output, its transient dying out. Middle: the Fit of the
# window's estimate on the steady-state test window, as the window slides. Bottom:
# the change per period and its significance against the noise; the estimate has
# converged where the significance has stayed under the tolerance.
fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
axes[0].plot(stream.t, stream.z[:, 0], lw=0.4, color="0.4")
axes[0].set_ylabel("measured y")
axes[1].plot(times, fits, color="#2c7fb8")
axes[1].set_ylim(0.5, 1.0)
axes[1].set_ylabel("Fit (17) of the window's\nestimate, test window")
history = est.history_
axes[2].semilogy(history[:, 0], history[:, 2], "o-", ms=3, label="relative change per period")
axes[2].semilogy(history[:, 0], history[:, 3], "s-", ms=3, label="its significance (vs the noise)")
axes[2].axhline(est.convergence_tol, color="k", lw=0.8, ls="--", label="convergence_tol")
axes[2].set_xlabel("t [s]")
axes[2].legend(loc="upper right", fontsize=8)
for ax in axes:
    if converged_at is not None:
        ax.axvline(converged_at, color="#d95f0e", lw=0.8)
fig.tight_layout()
plt.show()
