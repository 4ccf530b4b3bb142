"""
Your own plant: from python-control to a saved reduced model
============================================================

A damped Duffing oscillator written as a python-control ``NonlinearIOSystem``
becomes a :class:`momentmatch.NonlinearSystem`. Driven by a sinusoid from a
harmonic generator, its steady state gives the data; the reduced model (8) is saved
to a folder, loaded back, and simulated by python-control itself. Needs the
``control`` extra (in a clone: ``pip install -e ".[control]"``).
"""

import tempfile
from pathlib import Path

import control
import matplotlib.pyplot as plt
import numpy as np

import momentmatch as mm

duffing = control.NonlinearIOSystem(
    lambda t, x, u, p: [x[1], -x[0] - 0.5 * x[0] ** 3 - 0.4 * x[1] + u[0]],
    lambda t, x, u, p: x[:1], inputs=1, outputs=1, states=2, name="duffing")
plant = mm.NonlinearSystem.from_control(duffing)

# %%
# The generator: ``w' = S w`` with ``u = l(w) = w_1``, a cosine of frequency 0.7.
# Construction checks that the origin is an equilibrium of both.
S = np.array([[0.0, 0.7], [-0.7, 0.0]])
gen = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [1.0, 0.0])
data = mm.collect_data(plant, gen, (40.0, 58.0), 800, noise_variance=1e-4, rng=0)  # two periods of 8.98 s
# Measured instead: data = mm.Dataset.from_csv("lab.csv", generator=gen)

# %%
# Fit M2, design ``delta`` by pole placement along the orbit, and save. The
# designed ``delta`` is saved as its value; the generator holds lambdas, which a
# file cannot refer to, so ``load`` takes it again.
workdir = tempfile.TemporaryDirectory()
folder = Path(workdir.name) / "duffing_rom"
rom = mm.ReducedModel(gen, mm.KernelMoment().fit(data), mm.design_delta(gen))
rom.save(folder)
print(sorted(p.name for p in folder.iterdir()))
loaded = mm.load(folder, generator=gen)

# %%
# python-control simulates the loaded reduced model; once the plant's transient is
# gone, its output follows the plant's.
t = np.linspace(0.0, 60.0, 3001)
out = control.input_output_response(loaded.to_control(), t, np.cos(0.7 * t), [1.0, 0.0])
y = mm.simulate(plant, gen, t).y[:, 0]
late = t >= 40.0
print(f"Fit (17) after t = 40 s: {mm.fit_index(y[late], out.outputs[late]):.4f}")

fig, ax = plt.subplots(figsize=(8, 3.5))
ax.plot(t, y, "k--", label="plant (from x(0) = 0)")
ax.plot(t, out.outputs, color="C0", label="reduced model, in python-control")
ax.axvspan(40.0, 49.0, color="0.9", label="data window")
ax.set(xlabel="t [s]", ylabel="y")
ax.legend(loc="lower right")
fig.tight_layout()
workdir.cleanup()
