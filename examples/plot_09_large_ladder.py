"""
A 1000-state plant reduced to 2 states
======================================

The RL ladder of Doebeli et al. (``rl-ladder-1000`` in :mod:`momentmatch.benchmarks`)
has 1000 states, ``x' = T x - x∘x/2 - x∘x∘x/3 + e_1 u`` with ``T = tridiag(1, -2.2, 1)``,
and gives its Jacobian as a ``scipy.sparse`` matrix. Driven by a harmonic generator
of 2 rad/s, its steady-state output is learned by M2 from noisy samples, and the
reduced model (8) has the generator's 2 states.
"""

import matplotlib.pyplot as plt
import numpy as np

import momentmatch as mm

bench = mm.benchmarks.get("rl-ladder-1000")
plant, gen = bench.system, bench.generator
print(plant.n_states, "states;", type(plant.jac(np.zeros(1000), np.zeros(1))).__name__, "Jacobian")

# %%
# One Monte Carlo run of the benchmark: x0 drawn, the plant simulated from t = 0
# (LSODA: the ladder is not stiff), 1500 noisy samples on [50, 68.85] s, after ten
# time constants of its slowest mode.
run = bench.sample_run(0)
est = mm.KernelMoment().fit(run.data)
print("M2 chose", {k: float(f"{v:.3g}") for k, v in est.best_params_.items()})

# %%
# The reduced model (8): 2 states, with design_delta's gain (the error of xi - w
# shrinks 100-fold per period). Simulated from xi(0) = 0 with the plant's input, its
# output joins the plant's steady state within a few periods. On its way from 0 it
# passes states inside the generator's orbit, where no data lie: the
# ExtrapolationWarning says so.
rom = mm.ReducedModel(gen, est, bench.delta)
t = np.linspace(0.0, 40.0, 2001)
truth = mm.simulate(plant, gen, t)
reduced = rom.simulate(t, gen.input(truth.omega), np.zeros(2))
late = t >= 20.0
print(f"Fit (17) of the simulated reduced model for t >= 20 s: {mm.fit_index(truth.y[late], reduced.y[late]):.4f}")
print(f"Fit (17) of its steady-state output on the test window: "
      f"{mm.fit_index(run.test.y, rom.steady_state_output(run.test.omega)):.4f}")

fig, ax = plt.subplots(figsize=(8, 3.5))
ax.plot(t, truth.y[:, 0], "k--", label="plant, 1000 states (from x(0) = 0)")
ax.plot(t, reduced.y[:, 0], color="C0", label="reduced model, 2 states (from xi(0) = 0)")
ax.set(xlabel="t [s]", ylabel="y = x_1")
ax.legend(loc="lower right")
fig.tight_layout()
