"""Moment estimators: least squares (M1), kernel regression (M2)."""

from .base import MomentEstimator
from .kernel import KernelMoment, vanishing_gaussian_kernel
from .polynomial import PolynomialMoment

__all__ = ["MomentEstimator", "PolynomialMoment", "KernelMoment", "vanishing_gaussian_kernel"]
