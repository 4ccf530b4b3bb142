"""
The neural estimator and its trials
===================================

M3 is the paper's bias-free network with GeLU activations. ``FastSearch()`` searches
its five hyperparameters ``(L, n1, rho, lambda, eps)`` with Optuna's TPE sampler and
stops poor trainings early by successive halving: waves of trainings start
together, and at 1000 and again at 2500 iterations the best third of those still
running goes on, so about a ninth of each wave reaches 5000. The three best
configurations are then trained on two more train/validation splits, the best of
them on all nine, and its networks are averaged. Every training of the search is
in ``trials_``.
"""

import matplotlib.pyplot as plt
import numpy as np

import momentmatch as mm

mm.runtime.configure()  # one thread per compiled call, a training per core, JAX's on-disk cache

b = mm.benchmarks.get("s2")
run = b.sample_run(0)  # the Monte Carlo run drawn from seed 0: its data and its test trajectory
m3 = mm.NeuralMoment("gelu", search=mm.FastSearch(), seed=0).fit(run.data)
print("chosen:", m3.hyperparameters_)
print(f"{len(m3.trials_)} trainings in the search, {len(m3.members_)} networks averaged")

rom = mm.ReducedModel(b.generator, m3, mm.design_delta(b.generator))
y_hat = rom.steady_state_output(run.test.omega)
print(f"Fit (17) on the test window: {mm.fit_index(run.test.y, y_hat):.4f}")

# %%
# Left, each dot is one training, at the iterations it ran: those stopped at 1000
# or 2500 iterations are the ones successive halving cut short, and the line is the
# best validation MSE so far. Right, the reduced model with M3 on the test window.
mse = np.array([t["val_mse"] for t in m3.trials_])
iterations = np.array([t["iterations"] for t in m3.trials_])
index = np.arange(1, mse.size + 1)
fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.5))
for n in np.unique(iterations):
    left.semilogy(index[iterations == n], mse[iterations == n], "o", ms=4, label=f"{n} iterations")
left.semilogy(index, np.fmin.accumulate(mse), "k-", lw=1, label="best so far")
left.set(xlabel="training", ylabel="validation MSE", title="trials_")
left.legend(fontsize=8)
right.plot(run.test.t, run.test.y[:, 0], "k--", label="y (system)")
right.plot(run.test.t, y_hat[:, 0], color="C0", label="M3")
right.set(xlabel="t [s]", title="test window")
right.legend(loc="upper right", fontsize=8)
fig.tight_layout()
