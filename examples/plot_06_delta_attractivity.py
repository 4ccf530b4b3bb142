"""
Designing ``delta`` and checking attractivity
=============================================

The reduced model (8), ``xi' = s(xi) - delta(xi) l(xi) + delta(xi) u``, reproduces
the steady state ``W_hat(w(t))`` only if its invariant manifold ``xi = w``
attracts. Along the generator's periodic orbit, the error ``e = xi - w`` obeys a
periodic linear system; its Floquet multipliers must lie inside the unit circle.
The ``delta`` printed for S2 in the paper gives a spectral radius above 1 (finding
F2): started next to the manifold, the reduced model drifts away and diverges.
:func:`momentmatch.design_delta` places the multipliers inside the circle.
"""

import warnings

import matplotlib.pyplot as plt
import numpy as np

import momentmatch as mm

b = mm.benchmarks.get("s2")
designed = mm.design_delta(b.generator)
print(f"paper's delta: Floquet radius {mm.floquet_radius(b.generator, b.delta):.4f}")
print(f"designed delta {designed.value.ravel()}: Floquet radius {designed.floquet_radius:.2e}")

# %%
# The moment itself does not matter for attractivity: only ``s``, ``l`` and
# ``delta`` enter the error dynamics. Fit a cheap M1 and drive both reduced models
# by the generator's input, from ``xi(0) = w(0) + 1e-6``.
moment = mm.PolynomialMoment().fit(b.sample_run(0).data)
t = np.linspace(0.0, 250.0, 5001)
w = mm.simulate(b.system, b.generator, t)
xi0 = b.generator.omega0 + 1e-6
fig, ax = plt.subplots(figsize=(8, 3.5))
for label, delta in (("paper's delta", b.delta), ("design_delta", designed)):
    rom = mm.ReducedModel(b.generator, moment, delta)
    with warnings.catch_warnings():  # the drifting model leaves the data's region: that is the point
        warnings.simplefilter("ignore", mm.ExtrapolationWarning)
        xi = rom.simulate(t, w.u, xi0).xi
    ax.semilogy(t, np.linalg.norm(xi - w.omega, axis=1), label=label)
    print(f"{label}: {rom.attractivity(t_end=700.0)}")
ax.set(xlabel="t [s]", ylabel="|xi(t) - w(t)|")
ax.legend(loc="center right")
fig.tight_layout()
