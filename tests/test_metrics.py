import numpy as np
import pytest

import momentmatch as mm


def test_fit_by_hand_scalar():
    # mean 2; sum |y - mean| = 1 + 0 + 1 = 2; sum |y - y_hat| = 1  ->  1 - 1/2
    assert mm.fit_index([1.0, 2.0, 3.0], [1.0, 2.0, 4.0]) == pytest.approx(0.5)


def test_fit_by_hand_vector_uses_euclidean_norms_not_squares():
    y = np.array([[0.0, 0.0], [3.0, 4.0]])  # mean (1.5, 2): each deviation has norm 2.5
    y_hat = np.array([[0.0, 0.0], [0.0, 0.0]])  # errors 0 and 5
    assert mm.fit_index(y, y_hat) == pytest.approx(1.0 - 5.0 / 5.0)
    y_hat2 = np.array([[0.0, 0.0], [3.0, 4.0 + 1.0]])
    assert mm.fit_index(y, y_hat2) == pytest.approx(1.0 - 1.0 / 5.0)


def test_fit_perfect_mean_and_worse():
    y = np.sin(np.linspace(0, 6, 50))
    assert mm.fit_index(y, y) == 1.0
    assert mm.fit_index(y, np.full_like(y, y.mean())) == pytest.approx(0.0)
    assert mm.fit_index(y, -y) < 0.0
    assert mm.fit_index(y[:, None], y[:, None] + 0.1) == mm.fit_index(y, y + 0.1)


@pytest.mark.parametrize(
    "y, y_hat, message",
    [
        ([1.0, 2.0], [1.0, 2.0, 3.0], "y_hat: expected the shape of y"),
        ([1.0, 2.0], [1.0, np.nan], "y_hat: expected finite values"),
        ([1.0, np.inf], [1.0, 2.0], "y: expected finite values"),
        ([1.0, 1.0], [1.0, 2.0], "y: is constant"),
        ([], [], "y: expected at least one sample"),
    ],
)
def test_fit_errors(y, y_hat, message):
    with pytest.raises(mm.ValidationError, match=message):
        mm.fit_index(y, y_hat)
