"""
Quickstart: a reduced model of the spring-mass-damper S2
========================================================

Learn the moment of the paper's benchmark S2 from 1500 noisy steady-state samples
with the kernel estimator M2, build the reduced model (8) with a ``delta`` designed
to make it attractive, and score it with the Fit index (17) on a later test window.
This is the README's quickstart, with a picture.
"""

import matplotlib.pyplot as plt
import numpy as np

import momentmatch as mm

b = mm.benchmarks.get("s2")  # the spring-mass-damper of Section 6
rng = np.random.default_rng(0)  # every random draw has an explicit seed
data = mm.collect_data(b.system, b.generator, b.data_window, b.n_samples,
                       noise_variance=b.noise_variance, x0=b.sample_x0(rng), rng=rng)
moment = mm.KernelMoment().fit(data)  # M2: sigma and gamma by 10-fold CV x 5
delta = mm.design_delta(b.generator)  # attractive along the orbit (Floquet)
rom = mm.ReducedModel(b.generator, moment, delta)  # the reduced model (8)

# %%
# The test window lies after the data window; the reduced model's output on its
# invariant manifold is ``W_hat(w(t))``.
truth = mm.simulate(b.system, b.generator, b.test_times, b.sample_x0(rng))
y_hat = rom.steady_state_output(truth.omega)
print(f"Fit (17): {mm.fit_index(truth.y, y_hat):.4f}")
print("chosen:", moment.best_params_)
print("attractive:", rom.is_attractive(t_end=700.0))

# %%
# The data (noisy, grey), and on the test window the true output against the
# reduced model's.
fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.5), sharey=True)
left.plot(data.t, data.z[:, 0], ".", ms=2, color="0.6", label="z (data)")
left.set(title="data window", xlabel="t [s]", ylabel="y")
left.legend(loc="upper right")
right.plot(truth.t, truth.y[:, 0], "k--", label="y (system)")
right.plot(truth.t, y_hat[:, 0], color="C0", label="W_hat(w(t)) (reduced model)")
right.set(title="test window", xlabel="t [s]")
right.legend(loc="upper right")
fig.tight_layout()
