"""Hyperparameter calibration: GLIS-r, the paper's Gamma search, and the batched trainer."""

from .glisr import GLISr

__all__ = ["GLISr"]
