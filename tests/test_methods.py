import numpy as np
import pytest

import momentmatch as mm
from momentmatch import methods
from momentmatch.methods import METHODS, get_method


def test_one_registry_holds_every_methods_metadata():
    assert list(METHODS) == ["m1", "m1-printed", "m2", "m3", "m4", "m5"]
    assert [m.label for m in METHODS.values()] == ["M1", "M1 (as printed)", "M2", "M3", "M4", "M5"]
    assert METHODS["m3"].cost > METHODS["m2"].cost > METHODS["m1"].cost
    assert methods.label("m2") == "M2" and methods.colour("m3") == METHODS["m3"].colour
    assert methods.label("mine") == "MINE" and methods.colour("mine") == "grey"


def test_build_passes_the_run_seed_unless_params_fix_one():
    assert get_method("m2").build({}, seed=17).seed == 17
    assert get_method("m2").build({"seed": 3}, seed=17).seed == 3
    m4 = get_method("m4").build({}, seed=1)
    assert isinstance(m4, mm.NeuralMoment) and m4.activation == "tanh"


def test_m3_and_m4_stay_the_papers_network_whatever_the_estimators_default_and_m5_is_linear_plus(monkeypatch):
    from momentmatch.estimators.neural.estimator import NeuralMoment

    monkeypatch.setattr(NeuralMoment.__init__, "__kwdefaults__",  # a new default architecture
                        NeuralMoment.__init__.__kwdefaults__ | {"architecture": "highway"})
    assert NeuralMoment().architecture == "highway"
    for key in ("m3", "m4"):
        for from_table in (True, False):
            assert get_method(key).build({}, seed=0, from_table=from_table).architecture == "mlp"
        assert get_method(key).build({"architecture": "residual"}, seed=0).architecture == "residual"
    m5 = get_method("m5").build({"search": {"kind": "fast"}}, seed=0)
    assert (m5.architecture, m5.activation, type(m5.search)) == ("linear-plus", "gelu", mm.FastSearch)
    with pytest.raises(mm.ValidationError, match="methods.m5.architecture: fixed to 'linear-plus' by the method m5"):
        get_method("m5").check({"architecture": "mlp"})


def test_m1_as_printed_fixes_every_monomial_and_matlabs_backslash():
    est = get_method("m1-printed").build({"degree": 5}, seed=0)
    assert (est.selection, est.solver, est.degree) == (None, "backslash", 5)
    with pytest.raises(mm.ValidationError, match="methods.m1-printed.solver: fixed to 'backslash'"):
        get_method("m1-printed").check({"solver": "lstsq"})


def test_check_names_the_key():
    with pytest.raises(mm.ValidationError, match="methods.m3.activation: fixed to 'gelu' by the method m3"):
        get_method("m3").check({"activation": "tanh"})
    with pytest.raises(mm.ValidationError, match="methods.m1.degre: not a parameter of PolynomialMoment"):
        get_method("m1").check({"degre": 2})
    with pytest.raises(mm.ValidationError, match="methods: unknown method 'm9'"):
        get_method("m9")


def test_momentmatch_fit_m5_fits_and_saves_linear_plus_network(tmp_path, lti_data, monkeypatch):
    from momentmatch.cli import main

    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "lti_gen.py").write_text("from closed_forms import make_lti\ngenerator = make_lti().generator\n")
    lti_data.to_csv(tmp_path / "data.csv")
    (tmp_path / "m5.toml").write_text("[methods.m5]\nmax_iter = 20\n\n[methods.m5.search]\nkind = \"glisr\"\n"
                                      "budget = 3\nn_initial = 2\n\n[methods.m5.search.space]\nlayers = [2]\n"
                                      "widths = [8]\n")
    assert main(["fit", str(tmp_path / "data.csv"), "--generator", "lti_gen:generator", "--method", "m5",
                 "--config", str(tmp_path / "m5.toml"), "--out", str(tmp_path / "m5")]) == 0
    est = mm.load(tmp_path / "m5")
    assert (est.architecture_, est.activation_, est.best_params_["architecture"]) == ("linear-plus", "gelu",
                                                                                    "linear-plus")
    assert np.all(est.predict(np.zeros(2)) == 0.0)
    assert (tmp_path / "m5" / "fit_report.html").exists()
