import jax.numpy as jnp
import jax.scipy.special
import numpy as np
import pytest
from scipy.special import erf

import momentmatch as mm
from momentmatch.estimators.neural.network import ACTIVATIONS, forward, glorot_uniform, layer_widths


def test_layer_widths_follow_rho():
    assert layer_widths(2, 1, 5, 40, 1.0) == [2, 40, 40, 40, 40, 1]
    assert layer_widths(2, 1, 4, 30, 0.5) == [2, 30, 15, 8, 1]
    assert layer_widths(2, 1, 2, 20, 0.1) == [2, 20, 1]
    with pytest.raises(mm.ValidationError, match=r"rho: expected a value in \(0, 1\]"):
        layer_widths(2, 1, 3, 20, 1.5)


def test_glorot_uniform_limits():
    weights = glorot_uniform(np.random.default_rng(0), [2, 40, 30, 1])
    for w, (fan_in, fan_out) in zip(weights, [(2, 40), (40, 30), (30, 1)]):
        assert w.shape == (fan_out, fan_in)
        limit = np.sqrt(6 / (fan_in + fan_out))
        assert np.abs(w).max() <= limit and np.abs(w).max() > 0.8 * limit


def test_gelu_is_the_exact_p_phi_p_and_activations_vanish_at_zero():
    p = np.linspace(-4, 4, 81)
    np.testing.assert_allclose(ACTIVATIONS["gelu"](p), p * 0.5 * (1 + erf(p / np.sqrt(2))), rtol=1e-14, atol=1e-15)
    for phi in ACTIVATIONS.values():
        assert phi(np.zeros(3)).tolist() == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("activation", sorted(ACTIVATIONS))
def test_one_forward_pass_serves_numpy_and_jax(activation):
    """The same table entry, traced with jax.numpy, gives the NumPy values to float32 rounding."""
    weights = glorot_uniform(np.random.default_rng(2), [2, 20, 10, 1])
    x = np.random.default_rng(3).normal(size=(50, 2)).astype(np.float32)
    in_numpy = forward([w.astype(float) for w in weights], x.astype(float), activation)
    in_jax = forward([jnp.asarray(w) for w in weights], jnp.asarray(x), activation, jnp, jax.scipy.special)
    np.testing.assert_allclose(np.asarray(in_jax), in_numpy, rtol=1e-5, atol=1e-6)
    assert np.all(forward(weights, np.zeros((1, 2)), activation) == 0.0)
