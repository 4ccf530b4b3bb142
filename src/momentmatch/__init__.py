"""momentmatch: data-driven model order reduction of nonlinear systems by moment matching.

Learn the moment ``W`` of a nonlinear system (1) driven by a signal generator (2)
from noisy steady-state data (9), build the reduced model (8), and score it with
the Fit index (17). Reference: Scandella, Previtali & Moreschini, "Are Artificial
Neural Networks suitable for data-driven moment matching?".
"""

from . import benchmarks, runtime
from .benchmarks import Benchmark, SampledRun
from .collect import collect_data
from .data import Dataset, moment_input
from .delta import ConstantDelta, design_delta, floquet_radius
from .errors import (
    DivergenceError,
    ExtrapolationWarning,
    GridBoundaryWarning,
    MissingExtraError,
    MomentMatchError,
    MomentMatchWarning,
    NotFittedError,
    SimulationError,
    SteadyStateUnknownWarning,
    SteadyStateWarning,
    StudyNotFound,
    ValidationError,
)
from .estimators import (FastSearch, Fixed, GLISrSearch, KernelMoment, MomentEstimator, NeuralMoment, PolynomialMoment,
                         SearchSpace)
from .metrics import fit_index
from .persist import load, package_version
from .rom import Attractivity, ReducedModel, ReducedTrajectory
from .simulation import Trajectory, simulate
from .systems import NonlinearSystem, SignalGenerator

__version__ = package_version()

__all__ = [
    "Attractivity",
    "Benchmark",
    "ConstantDelta",
    "Dataset",
    "DivergenceError",
    "ExtrapolationWarning",
    "FastSearch",
    "Fixed",
    "GLISrSearch",
    "GridBoundaryWarning",
    "KernelMoment",
    "MomentEstimator",
    "MissingExtraError",
    "MomentMatchError",
    "MomentMatchWarning",
    "NeuralMoment",
    "NonlinearSystem",
    "NotFittedError",
    "PolynomialMoment",
    "ReducedModel",
    "ReducedTrajectory",
    "SampledRun",
    "SearchSpace",
    "SignalGenerator",
    "SimulationError",
    "SteadyStateUnknownWarning",
    "SteadyStateWarning",
    "StudyNotFound",
    "Trajectory",
    "ValidationError",
    "benchmarks",
    "collect_data",
    "design_delta",
    "fit_index",
    "floquet_radius",
    "load",
    "moment_input",
    "runtime",
    "simulate",
]
