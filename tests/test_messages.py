"""Messages a user can act on (issue 21, item 5): each names the field at fault and what was expected."""

import warnings

import numpy as np
import pytest

import momentmatch as mm
from momentmatch._checks import as_float_array, nonnegative_float, positive_float

S = np.array([[0.0, 1.0], [-1.0, 0.0]])


# --- numbers are numbers, everywhere the same way ----------------------------------------

@pytest.mark.parametrize("value, kind", [
    (["0", "1"], "strings"), (np.array(["0", "1"]), "strings"), ([b"0", b"1"], "bytes"),
    ([True, False], "booleans"), (np.array([True, False]), "booleans"), ([1.0, True], "booleans"),
    ([[1.0, 2.0], [3.0, "4"]], "strings"), (np.array([1.0, "2"], dtype=object), "strings"), ("12", "'12'"),
    (True, "True"), (np.array(b"1"), "bytes"),
])
def test_an_array_of_strings_bytes_or_booleans_is_refused(value, kind):
    with pytest.raises(mm.ValidationError, match=f"^x: expected an array of numbers, got {kind}"):
        as_float_array("x", value, (0, 1, 2))


@pytest.mark.parametrize("bad", ["1e-3", "1", True, np.bool_(True), b"1"])
def test_a_scalar_check_refuses_strings_and_booleans(bad):
    with pytest.raises(mm.ValidationError, match="^v: expected a non-negative number"):
        nonnegative_float("v", bad)
    with pytest.raises(mm.ValidationError, match="^v: expected a positive finite number"):  # as it did already
        positive_float("v", bad)
    # numbers of every numeric type are still numbers
    assert as_float_array("x", np.array([1, 2], dtype=np.int32), 1).tolist() == [1.0, 2.0]
    assert as_float_array("x", [np.float32(0.5), 2], 1).tolist() == [0.5, 2.0]
    assert nonnegative_float("v", np.int64(2)) == 2.0 and positive_float("r", np.float16(1.0)) == 1.0


def test_strings_where_numbers_go_are_refused_with_the_field_name(lti, lti_data):
    with pytest.raises(mm.ValidationError, match="^noise_variance: expected a non-negative number, got '1e-3'"):
        mm.collect_data(lti.system, lti.generator, (0.0, 1.0), 10, noise_variance="1e-3", rng=0)
    with pytest.raises(mm.ValidationError, match="^window: expected two numbers"):
        mm.collect_data(lti.system, lti.generator, ("0", "1"), 10)
    with pytest.raises(mm.ValidationError, match="^window: expected two numbers"):
        mm.collect_data(lti.system, lti.generator, (False, 1.0), 10)
    with pytest.raises(mm.ValidationError, match="^t: expected an array of numbers, got strings"):
        mm.Dataset([str(t) for t in lti_data.t], lti_data.omega, lti_data.z)
    with pytest.raises(mm.ValidationError, match="^t: expected an array of numbers, got strings"):
        mm.simulate(lti.system, lti.generator, ["0", "1"])
    with pytest.raises(mm.ValidationError, match="^rcond: expected a non-negative number"):
        mm.PolynomialMoment(rcond="1e-10").fit(lti_data)
    with pytest.raises(mm.ValidationError, match="^sigmas: expected an array of numbers, got strings"):
        mm.KernelMoment(sigmas=["1.0"], gammas=[1e-3]).fit(lti_data)
    with pytest.raises(mm.ValidationError, match=r"^rho_bounds: expected two numbers \(low, high\)"):
        mm.SearchSpace(rho_bounds=("0.1", "1.0"))
    with pytest.raises(mm.ValidationError, match="^omega0: expected an array of numbers, got booleans"):
        mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], [True, False])


# --- an omega0 of the wrong length ---------------------------------------------------

@pytest.mark.parametrize("omega0", [np.array([1.0, 0.0, 0.0]), np.array([1.0])])
def test_an_omega0_of_the_wrong_length_is_named_in_one_line(omega0):
    with pytest.raises(mm.ValidationError) as info:
        mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], omega0)
    message = str(info.value)
    assert info.value.loc == ('omega0',) and "\n" not in message
    assert message.startswith(f"omega0: has shape ({omega0.size},), and s failed on a state of that shape"), message
    assert "ValueError: matmul" in message and "expected omega0 with as many entries as the state that s takes" in message

    # s's own fault, a result of the wrong shape, still names s
    with pytest.raises(mm.ValidationError, match=r"^s: expected a result of shape \(2,\)"):
        mm.SignalGenerator(lambda w: np.zeros(3), lambda w: w[:1], [1.0, 0.0])


# --- sizes are checked before memory is allocated ---------------------------------------

def test_collect_data_says_how_many_samples_fit(lti):
    with pytest.raises(mm.ValidationError) as info:
        mm.collect_data(lti.system, lti.generator, (0.0, 1.0), n_samples=10**12)
    message = str(info.value)
    assert info.value.loc == ('n_samples',), message
    assert message.startswith("n_samples: the trajectory of w, x and y at N = 1000000000000 samples needs "), message
    assert " GiB, more than the " in message and "GiB of memory available; at most N = " in message
    largest = int(message.rsplit("at most N = ", 1)[1].split()[0])
    assert 0 < largest < 10**12


def test_the_memory_check_measures_the_path_and_finds_the_largest_n(lti, monkeypatch):
    from momentmatch import _checks
    from momentmatch.collect import collected_bytes

    budget = collected_bytes(5000, lti.system, lti.generator)
    monkeypatch.setattr(_checks, "available_memory", lambda: budget)
    with pytest.raises(mm.ValidationError, match="at most N = 5000 samples fit$"):
        mm.collect_data(lti.system, lti.generator, (0.0, 1.0), n_samples=5001)
    assert mm.collect_data(lti.system, lti.generator, (0.0, 1.0), n_samples=50).n_samples == 50
    monkeypatch.setattr(_checks, "available_memory", lambda: None)  # a system that cannot tell: no check
    assert mm.collect_data(lti.system, lti.generator, (0.0, 1.0), n_samples=20).n_samples == 20


def test_kernel_fit_refuses_a_dataset_whose_matrices_do_not_fit(lti_data, monkeypatch):
    from momentmatch import _checks
    from momentmatch.estimators.kernel import EXACT_PATH_MATRICES

    n = lti_data.n_samples  # 300
    monkeypatch.setattr(_checks, "available_memory", lambda: EXACT_PATH_MATRICES * 8 * 200**2)
    with pytest.raises(mm.ValidationError) as info:
        mm.KernelMoment(n_repeats=1).fit(lti_data)
    message = str(info.value)
    assert info.value.loc == ('dataset',) and not hasattr(mm.KernelMoment(), "coef_")
    assert message.startswith(f"dataset: KernelMoment's exact path ({EXACT_PATH_MATRICES} N x N kernel matrices) "
                              f"at N = {n} samples needs "), message
    assert message.endswith("at most N = 200 samples fit"), message
    monkeypatch.setattr(_checks, "available_memory", lambda: EXACT_PATH_MATRICES * 8 * n**2)
    assert mm.KernelMoment(sigmas=[1.0], gammas=[1e-3]).fit(lti_data).coef_.shape == (n, 1)


def test_the_kernel_path_holds_no_more_matrices_than_it_counts():
    import tracemalloc

    from momentmatch.estimators.kernel import EXACT_PATH_MATRICES

    t = np.linspace(0.0, 60.0, 600)
    data = mm.Dataset(t, np.column_stack((np.cos(t), np.sin(t))), np.sin(t) + 0.01 * np.cos(7 * t))
    tracemalloc.start()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", mm.GridBoundaryWarning)
            mm.KernelMoment(n_repeats=1, sigmas=[0.3, 1.0, 3.0]).fit(data)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak <= 1.1 * EXACT_PATH_MATRICES * 8 * data.n_samples**2, peak / (8 * data.n_samples**2)


# --- every config error carries its dotted path ---------------------------------------

@pytest.mark.parametrize("table, message", [
    ('[methods.m2]\nn_folds = "ten"\n', "methods.m2.n_folds: expected an integer >= 2, got 'ten'"),
    ("[methods.m2]\nn_repeats = true\n", "methods.m2.n_repeats: expected an integer >= 1, got True"),
    ('[methods.m2]\nsigmas = ["1"]\n', "methods.m2.sigmas: expected an array of numbers, got strings"),
])
def test_a_fit_config_error_names_the_dotted_path(tmp_path, table, message):
    from momentmatch.fit_predict import load_fit_config

    (tmp_path / "fit.toml").write_text(table)
    with pytest.raises(mm.ValidationError) as info:
        load_fit_config(tmp_path / "fit.toml", "m2")
    assert str(info.value).startswith(f"{tmp_path / 'fit.toml'}: {message}"), str(info.value)
    assert info.value.loc == tuple(message.split(":")[0].split("."))


def test_the_cli_fit_config_error_names_the_dotted_path(tmp_path, capsys):
    from momentmatch.cli import main

    import user_benchmark

    lti = user_benchmark.lti
    mm.collect_data(lti.system, lti.generator, (30.0, 40.0), 50).to_csv(tmp_path / "lab.csv")
    (tmp_path / "fit.toml").write_text('[methods.m2]\nn_folds = "ten"\n')
    assert main(["fit", str(tmp_path / "lab.csv"), "--generator", "user_benchmark:lti.generator", "--method",
                 "m2", "--config", str(tmp_path / "fit.toml"), "--out", str(tmp_path / "m")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("methods.m2.n_folds: expected an integer >= 2, got 'ten'"), err
    assert not (tmp_path / "m").exists()


@pytest.mark.parametrize("text, field, message", [
    ('runs = 2\nbenchmarks = ["s2"]\n[methods.m2]\nn_folds = "ten"\n', "methods.m2.n_folds",
     "methods.m2.n_folds: expected an integer >= 2, got 'ten'"),
    ('runs = 2\nbenchmarks = ["s2", "nope"]\n[methods.m1]\n', "benchmarks", "benchmarks: unknown name 'nope'"),
    ('runs = 2\nbenchmarks = "s2"\n[methods.m1]\n', "benchmarks", "benchmarks: expected a list of names"),
    ('runs = "2"\nbenchmarks = ["s2"]\n[methods.m1]\n', "runs", "runs: expected an integer >= 1, got '2'"),
])
def test_a_study_config_error_names_the_dotted_path(tmp_path, text, field, message):
    from momentmatch.study.config import load_config

    (tmp_path / "study.toml").write_text(text)
    with pytest.raises(mm.ValidationError) as info:
        load_config(tmp_path / "study.toml")
    assert str(info.value).startswith(f"{tmp_path / 'study.toml'}: {message}"), str(info.value)
    assert info.value.loc == tuple(field.split("."))
