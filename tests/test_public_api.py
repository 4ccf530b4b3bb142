"""Property-based robustness of the public API: malformed input raises ValidationError, by type.

Every callable of ``momentmatch.__all__`` and every public method has an entry in
CALLS: a valid call, built from small objects. Hypothesis (derandomized) replaces
one argument at a time by a malformed value. The call must then either succeed (the
value happened to be acceptable) or raise a ValidationError, or a documented
subclass. ``pytest.raises(ValueError)`` would not do: numpy's own ValueErrors, and
TypeErrors from deep inside scipy or JAX, are exactly what this test is for.
"""

from __future__ import annotations

import inspect
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import momentmatch as mm
from closed_forms import make_lti

MALFORMED = [
    None, "abc", "", -1, 0, 2.5, -0.5, np.nan, np.inf, True, [], [[1.0, 2.0]], [np.nan, 1.0],
    np.array([1 + 1j, 2.0]), np.zeros((2, 3, 4)), {"a": 1}, object(), (1, "x"),
]

LTI = make_lti()
DATA = mm.collect_data(LTI.system, LTI.generator, (30.0, 40.0), 60, noise_variance=1e-4, rng=0)
FITTED = mm.PolynomialMoment(degree=1).fit(DATA)
ROM = mm.ReducedModel(LTI.generator, FITTED, np.ones(2))
OMEGA = DATA.omega[:5]
SAVED = Path(tempfile.mkdtemp(prefix="momentmatch-api-"))
FITTED.save(SAVED / "m1")
DATA.to_csv(SAVED / "data.csv")


def _under(path):
    """A string path goes under SAVED, so that a malformed "abc" writes nothing in the working folder."""
    return SAVED / (path or "empty") if isinstance(path, str) else path


def _command(*argv) -> None:
    """A CLI call: exit code 2 (a one-line error, or argparse's usage) is the command's ValidationError."""
    from momentmatch.cli import main

    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse: a choice or a type it refuses
        code = exc.code
    if code == 2:
        raise mm.ValidationError("the command refused its arguments")
    assert code == 0


def _control_sys():
    import control

    return control.ss(LTI.A, LTI.B, LTI.C, LTI.D)


def _valid_neural():
    # One configuration, trained for two iterations: a malformed value that is acceptable stays cheap.
    return {"search": mm.Fixed(L=2, n1=4, rho=0.5, lam=1e-4, learning_rate=1e-2), "max_iter": 2, "verbose": 0}


#: name -> (the callable, its valid keyword arguments). A class's estimator entries
#: are "constructor then fit"; the CALLS of methods bind a valid object.
CALLS = {
    "NonlinearSystem": (mm.NonlinearSystem, lambda: dict(f=lambda x, u: -x + u, h=lambda x, u: x, n_states=1)),
    "SignalGenerator": (mm.SignalGenerator, lambda: dict(s=lambda w: np.array([w[1], -w[0]]), l=lambda w: w[:1],
                                                          omega0=[1.0, 0.0])),
    "Dataset": (mm.Dataset, lambda: dict(t=DATA.t, omega=DATA.omega, z=DATA.z, generator=LTI.generator,
                                         strictly_proper=True, experiment=np.zeros(60, dtype=int),
                                         trajectory_rtol=1e-2)),
    "Dataset.concatenate": (mm.Dataset.concatenate, lambda: dict(datasets=[DATA, DATA], generator=LTI.generator,
                                                                 trajectory_rtol=1e-2)),
    "design_delta": (mm.design_delta, lambda: dict(generator=LTI.generator, radius=1e-2, max_gain=10.0, seed=0)),
    "floquet_radius": (mm.floquet_radius, lambda: dict(generator=LTI.generator, delta=np.array([1.0, 0.5]))),
    "ConstantDelta": (mm.ConstantDelta, lambda: dict(value=[1.0, 0.5], floquet_radius=None)),
    "collect_data": (mm.collect_data, lambda: dict(system=LTI.system, generator=LTI.generator, window=(0.0, 1.0),
                                                   n_samples=10)),
    "simulate": (mm.simulate, lambda: dict(system=LTI.system, generator=LTI.generator, t=[0.0, 0.5, 1.0])),
    "fit_index": (mm.fit_index, lambda: dict(y=[1.0, 2.0, 3.0], y_hat=[1.0, 2.1, 2.9])),
    "moment_input": (mm.moment_input, lambda: dict(omega=OMEGA, generator=LTI.generator, strictly_proper=False)),
    "ReducedModel": (mm.ReducedModel, lambda: dict(generator=LTI.generator, moment=FITTED, delta=np.ones(2))),
    "benchmarks.get": (mm.benchmarks.get, lambda: dict(name="s2")),
    "PolynomialMoment": (lambda **kw: mm.PolynomialMoment(**kw).fit(DATA), lambda: dict(degree=1)),
    "KernelMoment": (lambda **kw: mm.KernelMoment(**kw).fit(DATA),
                     lambda: dict(sigmas=[1.0], gammas=[1e-3], n_folds=2, n_repeats=1, solver="auto", rank_tol=1e-12,
                                  max_rank=1000, low_rank_from=5000, verbose=0)),
    "NeuralMoment": (lambda **kw: mm.NeuralMoment(**kw).fit(DATA), _valid_neural),
    "FastSearch": (mm.FastSearch, lambda: dict(n_trainings=4, n_random=2, ensemble=1, splits=1, candidates=1,
                                               screen_splits=0, ema_decay=0.0)),
    "GLISrSearch": (mm.GLISrSearch, lambda: dict(budget=4, n_initial=2, ensemble=1, splits=1, candidates=1,
                                                 screen_splits=0, ema_decay=0.0)),
    "Fixed": (mm.Fixed, lambda: dict(L=2, n1=4, rho=0.5, lam=1e-4, learning_rate=1e-2, ema_decay=0.0)),
    "SearchSpace": (mm.SearchSpace, lambda: dict(layers=(2,), widths=(4,), rho_bounds=(0.1, 1.0),
                                                 lambda_bounds=(1e-6, 1e-1), lr_bounds=(1e-5, 1e-1))),
    "MomentEstimator.predict": (FITTED.predict, lambda: dict(omega=OMEGA)),
    "MomentEstimator.score": (FITTED.score, lambda: dict(X=OMEGA, y=DATA.z[:5])),
    "MomentEstimator.set_params": (lambda **kw: mm.PolynomialMoment().set_params(**kw).fit(DATA),
                                   lambda: dict(degree=2)),
    "ReducedModel.steady_state_output": (ROM.steady_state_output, lambda: dict(omega=OMEGA)),
    "ReducedModel.simulate": (ROM.simulate, lambda: dict(t=[0.0, 0.5, 1.0], u=lambda t: np.array([np.sin(t)]),
                                                          xi0=[0.1, 0.0], interpolation="cubic")),
    "SignalGenerator.input": (LTI.generator.input, lambda: dict(omega=OMEGA)),
    "SignalGenerator.period": (LTI.generator.period, lambda: dict(t_max=100.0)),
    "Benchmark.sample_x0": (mm.benchmarks.get("s2").sample_x0, lambda: dict(rng=0)),
    "Dataset.from_trajectory": (mm.Dataset.from_trajectory,
                                lambda: dict(trajectory=mm.simulate(LTI.system, LTI.generator, [0.0, 1.0]))),
    "load": (mm.load, lambda: dict(path=SAVED / "m1", generator=LTI.generator, delta=None, allow_imports=False)),
    "MomentEstimator.coverage": (FITTED.coverage, lambda: dict(omega=OMEGA)),
    # overwrite=True in the valid call: the folder holds the model of the call before.
    "MomentEstimator.save": (lambda path, references, overwrite: FITTED.save(_under(path), references, overwrite),
                             lambda: dict(path=SAVED / "m1-again", references={"generator": "user_benchmark:lti.generator"},
                                          overwrite=True)),
    "ReducedModel.save": (lambda path, references, overwrite: ROM.save(_under(path), references, overwrite=overwrite),
                          lambda: dict(path=SAVED / "rom", references=None, overwrite=True)),
    "ReducedModel.to_control": (ROM.to_control, lambda: dict(name="rom")),
    "NonlinearSystem.from_control": (mm.NonlinearSystem.from_control,
                                     lambda: dict(sys=_control_sys(), jac=None, params=None, strictly_proper=None)),
    # --force: "fitted" holds the model of the call before, which would refuse every later call.
    "cli fit": (lambda data, generator, method, out: _command("fit", data, "--generator", generator, "--method",
                                                              method, "--out", _under(str(out)), "--force"),
                lambda: dict(data=SAVED / "data.csv", generator="user_benchmark:lti.generator", method="m1",
                             out="fitted")),
    "cli predict": (lambda model, omega, out: _command("predict", model, "--omega", omega, "--out", _under(str(out))),
                    lambda: dict(model=SAVED / "m1", omega=SAVED / "data.csv", out="y.csv")),
}


#: Public names that take no input of their own: exceptions, warnings, results, and the
#: modules (runtime.configure changes the process; tests/test_runtime.py covers it).
NOT_CALLED = {"Attractivity", "Benchmark", "DivergenceError", "ExtrapolationWarning", "GridBoundaryWarning",
              "MissingExtraError", "MomentMatchError", "StudyNotFound", "MomentMatchWarning", "SteadyStateWarning",
              "SteadyStateUnknownWarning",
              "NotFittedError", "ReducedTrajectory", "SampledRun", "SimulationError", "Trajectory",
              "ValidationError", "benchmarks", "runtime", "MomentEstimator"}


def test_every_public_callable_and_method_has_an_entry():
    covered = {name.split(".")[0] for name in CALLS} | NOT_CALLED
    assert {"cli fit", "cli predict"} <= set(CALLS)
    assert set(mm.__all__) <= covered, sorted(set(mm.__all__) - covered)
    for cls, methods in ((mm.ReducedModel, ("steady_state_output", "simulate", "save", "to_control")),
                         (mm.SignalGenerator, ("input", "period")),
                         (mm.MomentEstimator, ("predict", "score", "set_params", "coverage", "save"))):
        public = {n for n, _ in inspect.getmembers(cls, inspect.isfunction) if not n.startswith("_")}
        documented = {n.split(".")[1] for n in CALLS if n.startswith(cls.__name__ + ".")}
        assert set(methods) <= documented
        assert public - documented <= {"vector_field", "attractivity", "is_attractive", "get_params", "fit",
                                       "check_params", "check_fitted", "to_state",
                                       "input_rows"}  # input_rows: for arrays checked by its caller


CASES = [(name, param) for name, (_, valid) in CALLS.items() for param in valid()]


@pytest.mark.parametrize("name, param", CASES)
@settings(max_examples=len(MALFORMED), derandomize=True, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(bad=st.sampled_from(MALFORMED))
def test_malformed_arguments_raise_validation_error(name, param, bad):
    func, valid = CALLS[name]
    kwargs = valid() | {param: bad}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            func(**kwargs)
        except mm.ValidationError:
            pass
        except mm.SimulationError:
            # A well-formed value that stops the solver (a tiny bound) is a documented outcome.
            assert name in ("simulate", "collect_data", "ReducedModel.simulate", "SignalGenerator.period")
