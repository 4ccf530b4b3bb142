"""
An LTI plant: the estimated moment against the exact ``C Pi``
=============================================================

For a linear plant ``x' = A x + B u``, ``y = C x`` driven by ``w' = S w``,
``u = L w``, the invariant manifold is ``x = Pi w`` with ``Pi`` the solution of the
Sylvester equation ``A Pi + B L = Pi S``, and the moment is ``W(w) = C Pi w``. The
estimators do not know this: they learn ``W`` from noisy samples. Here M1 (least
squares on monomials) and M2 (kernel regression) are checked against the closed
form.
"""

import matplotlib.pyplot as plt
import numpy as np
from scipy.linalg import solve_sylvester

import momentmatch as mm

A = np.array([[-1.0, 0.5, 0.0], [0.0, -2.0, 1.0], [0.2, 0.0, -3.0]])
B = np.array([[1.0], [0.0], [0.5]])
C = np.array([[1.0, -1.0, 2.0]])
S = np.array([[0.0, 0.7], [-0.7, 0.0]])
L = np.array([[1.0, 0.0]])
plant = mm.NonlinearSystem(lambda x, u: A @ x + B @ u, lambda x, u: C @ x, 3, jac=lambda x, u: A)
gen = mm.SignalGenerator(lambda w: S @ w, lambda w: L @ w, [1.0, 0.5])

Pi = solve_sylvester(A, -S, -B @ L)  # A Pi - Pi S = -B L
print("C Pi =", C @ Pi)

# %%
# Data from the steady state (the plant's slowest mode has decayed by t = 30 s),
# with noise of variance 1e-4.
data = mm.collect_data(plant, gen, (30.0, 48.0), 600, noise_variance=1e-4, rng=1)
m1 = mm.PolynomialMoment().fit(data)
m2 = mm.KernelMoment().fit(data)  # warns: a linear W wants an ever wider Gaussian kernel

# %%
# M1 chooses its degree by BIC. ``user_coef_`` is its polynomial in the user's
# ``q(w) = w``, so the rows of the two degree-1 monomials estimate ``C Pi``.
linear = m1.exponents_.sum(axis=1) == 1
which = m1.exponents_[linear].argmax(axis=1)  # the monomial w_k of each such row
estimate = np.zeros(2)
estimate[which] = m1.user_coef_[linear, 0]
print("degree chosen:", m1.best_params_["degree"])
print("M1's estimate of C Pi:", estimate, " error:", np.abs(estimate - (C @ Pi)[0]).max())

# %%
# Along the generator's orbit, the two estimates and the exact moment. Both
# estimators vanish exactly at ``w = 0``, as every moment does.
theta = np.linspace(0.0, 2 * np.pi, 200)
radius = np.linalg.norm(gen.omega0)
orbit = radius * np.column_stack((np.cos(theta), np.sin(theta)))
exact = orbit @ (C @ Pi).T
print("W_hat(0):", m1.predict(np.zeros((1, 2)), check_extrapolation=False)[0, 0],
      m2.predict(np.zeros((1, 2)), check_extrapolation=False)[0, 0])

fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
top.plot(theta, exact[:, 0], "k--", label="C Pi w (exact)")
top.plot(theta, m1.predict(orbit)[:, 0], color="C1", label="M1")
top.plot(theta, m2.predict(orbit)[:, 0], color="C0", label="M2")
top.set(ylabel="W(w)")
top.legend(loc="upper right")
bottom.semilogy(theta, np.abs(m1.predict(orbit) - exact)[:, 0], color="C1", label="M1")
bottom.semilogy(theta, np.abs(m2.predict(orbit) - exact)[:, 0], color="C0", label="M2")
bottom.set(xlabel="angle of w on its orbit [rad]", ylabel="|W_hat - W|")
fig.tight_layout()
