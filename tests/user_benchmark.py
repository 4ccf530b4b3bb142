"""A user's own benchmark, importable as ``user_benchmark:lti`` (tests of module:attribute)."""

import dataclasses

import numpy as np

import momentmatch as mm

_A = np.array([[-1.0, 0.5], [0.0, -2.0]])
_B = np.array([[1.0], [0.5]])
_S = np.array([[0.0, 0.8], [-0.8, 0.0]])

lti = mm.Benchmark(
    name="lti",
    description="a 2-state LTI system with a harmonic generator",
    system=mm.NonlinearSystem(lambda x, u: _A @ x + _B @ u, lambda x, u: x[:1] + 0.2 * x[1:] ** 2, 2,
                              jac=lambda x, u: _A),
    generator=mm.SignalGenerator(lambda w: _S @ w, lambda w: w[:1], np.array([1.0, 0.0])),
    delta=lambda w: np.array([1.0, 0.0]),
    noise_variance=1e-4,
    x0_variance=0.1,
    data_window=(30.0, 40.0),
    n_samples=200,
    test_times=np.linspace(50.0, 55.0, 300),
)

not_a_benchmark = 3

# As many samples and test points as the paper's benchmarks: predicting M2 is then a product
# large enough for BLAS to split over its threads (tests/study/test_executor.py).
dense = dataclasses.replace(lti, name="dense", n_samples=1500, test_times=np.linspace(50.0, 60.0, 10_000))
