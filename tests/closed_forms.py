"""Closed forms the numerics are tested against: an LTI system and its moment C Pi."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_sylvester

import momentmatch as mm

FREQUENCY = 0.7


@dataclass
class LTICase:
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    S: np.ndarray
    L: np.ndarray
    system: mm.NonlinearSystem
    generator: mm.SignalGenerator

    @property
    def Pi(self) -> np.ndarray:
        """Solution of the Sylvester equation A Pi + B L = Pi S, i.e. (4) for an LTI system."""
        return solve_sylvester(self.A, -self.S, -self.B @ self.L)

    @property
    def moment_matrix(self) -> np.ndarray:
        """W(w) = (C Pi + D L) w, the moment (6)."""
        return self.C @ self.Pi + self.D @ self.L


def make_lti(strictly_proper: bool = True) -> LTICase:
    A = np.array([[-1.0, 0.5, 0.0], [0.0, -2.0, 1.0], [0.2, 0.0, -3.0]])
    B = np.array([[1.0], [0.0], [0.5]])
    C = np.array([[1.0, -1.0, 2.0]])
    D = np.zeros((1, 1)) if strictly_proper else np.array([[0.3]])
    S = np.array([[0.0, FREQUENCY], [-FREQUENCY, 0.0]])
    L = np.array([[1.0, 0.0]])
    system = mm.NonlinearSystem(
        lambda x, u: A @ x + B @ u, lambda x, u: C @ x + D @ u, 3,
        strictly_proper=strictly_proper, jac=lambda x, u: A,
    )
    generator = mm.SignalGenerator(lambda w: S @ w, lambda w: L @ w, np.array([1.0, 0.5]))
    return LTICase(A, B, C, D, S, L, system, generator)
