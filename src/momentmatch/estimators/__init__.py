"""Moment estimators: least squares (M1), kernel regression (M2), neural networks (M3/M4)."""

from .base import MomentEstimator
from .kernel import KernelMoment, vanishing_gaussian_kernel
from .neural import NeuralMoment
from .polynomial import PolynomialMoment

__all__ = ["MomentEstimator", "PolynomialMoment", "KernelMoment", "NeuralMoment", "vanishing_gaussian_kernel"]
