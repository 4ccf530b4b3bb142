import pickle

import pytest

import momentmatch as mm
from momentmatch.cli import _as_flags
from momentmatch.errors import TrajectoryMismatch, dotted


def test_every_error_derives_from_one_base_and_bad_input_is_a_value_error():
    for cls in (mm.ValidationError, mm.NotFittedError, mm.SimulationError, mm.DivergenceError):
        assert issubclass(cls, mm.MomentMatchError)
    assert issubclass(mm.ValidationError, ValueError) and issubclass(mm.NotFittedError, mm.ValidationError)
    assert issubclass(mm.DivergenceError, mm.SimulationError) and issubclass(mm.SimulationError, RuntimeError)
    assert mm.SimulationError("stopped", t_reached=2.5).t_reached == 2.5
    assert issubclass(mm.GridBoundaryWarning, UserWarning)


# --- where an error is: loc, nesting, a file, and advice each caller spells ----------------------

def test_the_message_is_composed_from_its_location_and_its_problem():
    exc = mm.ValidationError(("omega", 3), "expected a finite number, got nan")
    assert exc.loc == ("omega", 3) and exc.problem == "expected a finite number, got nan"
    assert str(exc) == "omega[3]: expected a finite number, got nan"
    assert mm.ValidationError("n_folds", "too few").loc == ("n_folds",)
    assert mm.ValidationError("a whole message").loc == ()
    assert dotted(("methods", "m2", "n_folds")) == "methods.m2.n_folds" and dotted(()) is None
    with pytest.raises(TypeError):
        mm.ValidationError("a", "b", "c")


def test_field_is_the_dotted_location_until_0_4():
    with pytest.warns(DeprecationWarning, match="read loc"):
        assert mm.ValidationError(("omega", 3), "bad").field == "omega[3]"
    with pytest.warns(DeprecationWarning):
        assert mm.ValidationError("a whole message").field is None


def test_nesting_adds_a_prefix_and_a_file_leads_the_message():
    inner = mm.ValidationError("n_folds", "expected an integer >= 2, got 1")
    nested = inner.at("methods", "m2")
    assert nested.loc == ("methods", "m2", "n_folds") and str(nested) == "methods.m2.n_folds: expected an integer >= 2, got 1"
    assert inner.loc == ("n_folds",)  # the original is left as it was
    found = nested.within("study.toml")
    assert str(found) == "study.toml: methods.m2.n_folds: expected an integer >= 2, got 1"
    assert found.loc == nested.loc and found.source == "study.toml" and type(found) is mm.ValidationError


def test_a_subclass_keeps_its_class_and_attributes_when_nested_and_when_pickled():
    sklearn_exceptions = pytest.importorskip("sklearn.exceptions")
    not_fitted = mm.errors.not_fitted_error("KernelMoment: not fitted yet")
    assert isinstance(not_fitted.at("estimator"), sklearn_exceptions.NotFittedError)
    missing = mm.MissingExtraError("NeuralMoment.fit", "jax not installed", extra="neural").at("methods")
    assert missing.msg == str(missing) == "methods.NeuralMoment.fit: jax not installed" and missing.extra == "neural"
    exc = mm.errors.FolderNotEmpty("out", "m exists and is not empty", folder="m", entries=["a"])
    for copy in (exc.at("fit"), pickle.loads(pickle.dumps(exc))):
        assert type(copy) is mm.errors.FolderNotEmpty and copy.entries == ["a"] and copy.folder == "m"
    back = pickle.loads(pickle.dumps(exc.at("fit")))
    assert back.loc == ("fit", "out") and str(back) == str(exc.at("fit"))


def test_advice_names_its_settings_in_python_and_the_command_line_names_its_flags(tmp_path):
    exc = TrajectoryMismatch("does not follow the generator").within("lab.csv")
    assert exc.loc == ("omega",) and exc.settings == {"trajectory_rtol": None}
    assert str(exc) == ("lab.csv: omega: does not follow the generator; if omega is measured with noise, "
                        "trajectory_rtol=None skips this check")
    assert str(_as_flags(exc, "fit_csv")) == ("lab.csv: omega: does not follow the generator; if omega is measured with "
                                          "noise, --trajectory-rtol none skips this check")
    path = tmp_path / "eu.csv"
    path.write_text("t;omega_1;z_1\n0;1,5;2\n")
    with pytest.raises(mm.ValidationError) as info:
        mm.Dataset.from_csv(path)
    assert info.value.settings == {"delimiter": ";", "decimal": ","} and "delimiter=';'" in str(info.value)
    assert "--delimiter ';' (and --decimal ','" in str(_as_flags(info.value, "fit_csv"))


def test_the_command_line_names_a_flag_for_its_own_parameters_only():
    assert str(_as_flags(mm.ValidationError("out", "is a file"), "fit_csv")) == "--out: is a file"
    assert str(_as_flags(mm.ValidationError(("cluster", "memory"), "too much"), "SlurmSettings")) == "--slurm-memory: too much"
    # a key of a file keeps its name: the flag --methods does not set methods.m2.n_folds, nor out in a file
    assert str(_as_flags(mm.ValidationError(("methods", "m2", "n_folds"), "bad"), "with_overrides")) == "methods.m2.n_folds: bad"
    assert str(_as_flags(mm.ValidationError("out", "bad", source="f.toml"), "fit_csv")) == "f.toml: out: bad"


def test_a_key_of_a_study_file_keeps_its_path_and_the_file_leads(tmp_path):
    from momentmatch.study.config import load_config

    study = tmp_path / "study.toml"
    study.write_text('runs = 2\nbenchmarks = ["s2"]\n[methods.m2]\nn_folds = 1\n')
    with pytest.raises(mm.ValidationError) as info:
        load_config(study)
    assert info.value.loc == ("methods", "m2", "n_folds") and info.value.source == str(study)
    assert str(info.value).startswith(f"{study}: methods.m2.n_folds: ")
