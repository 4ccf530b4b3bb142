"""
Several experiments: covering the generator's state space
=========================================================

One experiment at one amplitude shows the moment only on one orbit of the
generator. A reduced model used at another amplitude then extrapolates, and for a
nonlinear plant that is where it goes wrong. Experiments at several amplitudes,
joined with :meth:`momentmatch.Dataset.concatenate`, cover the region in between.
``coverage`` measures how far a state lies from the data, in data spacings, and
``predict`` warns (:class:`momentmatch.ExtrapolationWarning`) when many states lie
beyond 3.
"""

import warnings

import matplotlib.pyplot as plt
import numpy as np

import momentmatch as mm

plant = mm.NonlinearSystem(lambda x, u: np.array([x[1], -x[0] - 0.5 * x[0] ** 3 - 0.4 * x[1] + u[0]]),
                           lambda x, u: x[:1], 2)
S = np.array([[0.0, 0.7], [-0.7, 0.0]])


def s(w):
    return S @ w


def l(w):
    return w[:1]


def generator(amplitude):
    """The same generator, started on the orbit of radius ``amplitude``."""
    return mm.SignalGenerator(s, l, [amplitude, 0.0])


def experiment(amplitude, seed):
    return mm.collect_data(plant, generator(amplitude), (40.0, 58.0), 400, noise_variance=1e-2, rng=seed)


one = experiment(1.0, seed=0)
several = mm.Dataset.concatenate([experiment(a, seed=k) for k, a in enumerate((0.5, 1.0, 1.5, 2.0))])
print(f"{several.n_experiments} experiments, {several.n_samples} samples")

moments = {"one experiment": mm.KernelMoment().fit(one), "four experiments": mm.KernelMoment().fit(several)}

# %%
# The steady state at amplitude 1.5, and at 1.75, between two experiments' orbits.
# ``coverage`` counts data spacings, the distance between neighbouring samples
# along an orbit, so a state between two orbits still counts as extrapolated even
# where the moment interpolates well; an experiment at the amplitude of use is
# what makes the warning go away.
t = np.linspace(40.0, 58.0, 900)
truths = {a: mm.simulate(plant, generator(a), t) for a in (1.5, 1.75)}
for label, moment in moments.items():
    for a, truth in truths.items():
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", mm.ExtrapolationWarning)
            y_hat = moment.predict(truth.omega)
        print(f"{label}, amplitude {a}: Fit (17) {mm.fit_index(truth.y, y_hat):.4f}, median coverage "
              f"{np.median(moment.coverage(truth.omega)):.1f} spacings, {len(caught)} ExtrapolationWarning")

# %%
# The data in the generator's state space, and the predictions at amplitude 1.5.
truth = truths[1.5]
fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
left.plot(several.omega[:, 0], several.omega[:, 1], ".", ms=4, color="C0", label="four experiments")
left.plot(one.omega[:, 0], one.omega[:, 1], ".", ms=2, color="C1", label="one experiment")
for (label, moment), color in zip(moments.items(), ("C1", "C0")):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mm.ExtrapolationWarning)  # counted above
        y_hat = moment.predict(truth.omega)
    right.plot(t, y_hat[:, 0], color=color, label=label)
left.plot(truth.omega[:, 0], truth.omega[:, 1], "k--", label="test orbit")
left.set(xlabel="w_1", ylabel="w_2", title="data in the generator's state space", aspect="equal")
left.legend(loc="upper right", fontsize=8)
right.plot(t, truth.y[:, 0], "k--", label="system")
right.set(xlabel="t [s]", ylabel="y", title="steady state at amplitude 1.5")
right.legend(loc="upper right", fontsize=8)
fig.tight_layout()
