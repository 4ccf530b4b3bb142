"""Moment estimators: least squares (M1), kernel regression (M2), neural networks (M3/M4)."""

from .base import MomentEstimator
from .kernel import KernelMoment, vanishing_gaussian_kernel
from .neural import FastSearch, Fixed, GLISrSearch, NeuralMoment, SearchSpace
from .polynomial import PolynomialMoment

__all__ = ["FastSearch", "Fixed", "GLISrSearch", "KernelMoment", "MomentEstimator", "NeuralMoment", "PolynomialMoment",
           "SearchSpace", "vanishing_gaussian_kernel"]
