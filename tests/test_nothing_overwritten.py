"""Nothing ignored, nothing overwritten (issue 21, item 4): saving, `momentmatch fit --force`, predict's columns."""

import json

import numpy as np
import pytest

import momentmatch as mm
from momentmatch import persist
from momentmatch.cli import main

from test_cli_plant import write_plant


@pytest.fixture(scope="module")
def fitted():
    from closed_forms import make_lti

    case = make_lti()
    data = mm.collect_data(case.system, case.generator, (30.0, 40.0), 120)
    return case, mm.PolynomialMoment(degree=2).fit(data)


def _files(folder):
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))


# --- save(path, overwrite=False) -----------------------------------------------------------

def test_save_refuses_a_folder_of_other_files_and_overwrite_leaves_them(fitted, tmp_path):
    _, est = fitted
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "notes.txt").write_text("mine")
    (folder / "sub").mkdir()
    with pytest.raises(mm.ValidationError) as info:
        est.save(folder)
    message = str(info.value)
    assert message.startswith(f"path: {folder} exists and is not empty (it holds notes.txt, sub)"), message
    assert "overwrite=True" in message and info.value.loc == ('path',)
    assert _files(folder) == ["notes.txt", "sub"]  # no model.json mixed among them
    est.save(folder, overwrite=True)
    assert _files(folder) == ["arrays.npz", "model.json", "notes.txt", "sub"]
    assert (folder / "notes.txt").read_text() == "mine"
    assert mm.load(folder).get_params() == est.get_params()

    (tmp_path / "empty").mkdir()  # a new or an empty folder needs no overwrite
    est.save(tmp_path / "empty")
    est.save(tmp_path / "new" / "deeper")
    assert _files(tmp_path / "new" / "deeper") == _files(tmp_path / "empty") == ["arrays.npz", "model.json"]


def test_a_model_is_not_replaced_without_overwrite(fitted, tmp_path):
    case, est = fitted
    est.save(tmp_path / "m")
    before = (tmp_path / "m" / "model.json").read_bytes()
    rom = mm.ReducedModel(case.generator, est, np.ones(2))
    with pytest.raises(mm.ValidationError, match=r"^path: .* is not empty \(it holds arrays.npz, model.json\)"):
        rom.save(tmp_path / "m")
    assert (tmp_path / "m" / "model.json").read_bytes() == before
    with pytest.raises(mm.ValidationError, match="^overwrite: expected True or False, got 'yes'"):
        rom.save(tmp_path / "m", overwrite="yes")
    rom.save(tmp_path / "m", overwrite=True)
    assert json.loads((tmp_path / "m" / "model.json").read_text())["class"] == "ReducedModel"
    from momentmatch.errors import FolderNotEmpty

    for name in ("a", "b", "c"):
        (tmp_path / "m" / name).write_text(name)
    with pytest.raises(FolderNotEmpty, match=r"^out: .* \(it holds a, arrays.npz, b and 2 more\)") as info:
        persist.check_empty(tmp_path / "m", "out")
    assert info.value.entries == ["a", "arrays.npz", "b", "c", "model.json"] and info.value.loc == ('out',)


# --- momentmatch fit --force ---------------------------------------------------------------

@pytest.fixture
def plant(tmp_path, monkeypatch):
    write_plant(tmp_path, monkeypatch, 200)
    return tmp_path


def _fit(tmp, *extra):
    return main(["fit", str(tmp / "lab.csv"), "--generator", "my_plant:generator", "--method", "m1",
                 "--out", str(tmp / "model"), *extra])


def test_fit_refuses_an_existing_out_with_cli_advice(plant, capsys):
    out = plant / "model"
    out.mkdir()
    (out / "readme.txt").write_text("keep")
    assert _fit(plant) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"momentmatch: error: --out: {out} exists and is not empty (it holds readme.txt)"), err
    assert "--force replaces the model files" in err and "overwrite=True" not in err and "\n" not in err
    assert _files(out) == ["readme.txt"]
    assert _fit(plant, "--force") == 0
    assert (out / "readme.txt").read_text() == "keep" and (out / "model.json").is_file()
    assert _fit(plant) == 2  # its own earlier model is not replaced without --force either


def test_fit_force_leaves_no_reduced_model_of_an_earlier_fit(plant):
    out = plant / "model"
    assert _fit(plant, "--delta", "2,0") == 0
    (out / "reduced_model" / "mine.txt").write_text("keep")
    assert _fit(plant, "--force") == 0
    assert _files(out / "reduced_model") == ["mine.txt"]  # the earlier reduced model is gone, the user's file kept
    (out / "reduced_model" / "mine.txt").unlink()
    assert _fit(plant, "--delta", "2,0", "--force") == 0
    assert _fit(plant, "--force") == 0
    assert not (out / "reduced_model").exists()


@pytest.mark.filterwarnings("ignore::momentmatch.GridBoundaryWarning")
def test_fit_force_replaces_its_own_figures(plant):
    out = plant / "model"
    (plant / "m2.toml").write_text("[methods.m2]\nn_repeats = 1\n")
    assert main(["fit", str(plant / "lab.csv"), "--generator", "my_plant:generator", "--method", "m2",
                 "--config", str(plant / "m2.toml"), "--out", str(out)]) == 0
    assert (out / "fit_cv.png").is_file()
    assert _fit(plant, "--force") == 0
    assert "fit_cv.png" not in _files(out) and mm.load(out).__class__ is mm.PolynomialMoment
    assert set(_files(out)) == {"arrays.npz", "model.json", "fit_report.html", "fit_moment.png", "fit_residuals.png"}


# --- momentmatch predict: no column ignored that the model should have had -----------------

def test_predict_refuses_omega_columns_the_model_does_not_have(plant, capsys):
    assert _fit(plant) == 0
    (plant / "w3.csv").write_text("omega_1,omega_2,omega_3\n1,0,0\n")
    assert main(["predict", str(plant / "model"), "--omega", str(plant / "w3.csv"), "--out", str(plant / "y.csv")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "column omega_3" in err and "expected the model's omega_1, omega_2" in err, err
    assert not (plant / "y.csv").exists()
    (plant / "t.csv").write_text("t,omega_1,omega_2,z_1\n0,1,0,0.5\n")  # Dataset.to_csv's columns: t and z_1 ignored
    assert main(["predict", str(plant / "model"), "--omega", str(plant / "t.csv"), "--out", str(plant / "y.csv")]) == 0
    assert (plant / "y.csv").read_text().splitlines()[0] == "omega_1,omega_2,y_hat_1"


# --- momentmatch fit --config: a file without the method's table ---------------------------

@pytest.mark.parametrize("text, has", [
    ("[methods.m3]\nbudget = 3\n", "it has [methods.m3]"),
    ("[methods.m2]\n[methods.m3]\n", "it has [methods.m2], [methods.m3]"),
    ("", "it has no [methods.*] table"),
])
def test_fit_refuses_a_config_without_a_table_for_the_method(plant, capsys, text, has):
    (plant / "fit.toml").write_text(text)
    assert _fit(plant, "--config", str(plant / "fit.toml")) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"momentmatch: error: --config: {plant / 'fit.toml'} has no [methods.m1] table; "), err
    assert has in err and "\n" not in err
    assert not (plant / "model").exists()


# --- CLI messages give CLI advice ------------------------------------------------------------

def test_predict_asks_for_flags_not_load_keywords(plant, capsys):
    assert _fit(plant, "--delta", "2,0") == 0
    (plant / "w.csv").write_text("omega_1,omega_2\n1,0\n")
    predict = ["predict", str(plant / "model" / "reduced_model"), "--omega", str(plant / "w.csv"), "--out",
               str(plant / "y.csv")]
    assert main(predict) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("momentmatch: error: --generator: the model refers to 'my_plant:generator'; "
                          "pass --generator MODULE:ATTR, or --allow-imports to import it"), err
    assert "load(path" not in err and "allow_imports=True" not in err and "\n" not in err
    assert main(predict + ["--allow-imports"]) == 0
    assert main(predict + ["--generator", "my_plant:generator"]) == 0


def test_predict_of_a_model_saved_with_lambdas_names_the_flag(fitted, tmp_path, capsys):
    case, est = fitted
    generator = mm.SignalGenerator(lambda w: case.generator.s(w), lambda w: case.generator.l(w), case.generator.omega0)
    mm.ReducedModel(generator, est, lambda xi: np.ones(2)).save(tmp_path / "rom")
    (tmp_path / "w.csv").write_text("omega_1,omega_2\n1,0\n")
    assert main(["predict", str(tmp_path / "rom"), "--omega", str(tmp_path / "w.csv"), "--out",
                 str(tmp_path / "y.csv")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("momentmatch: error: --generator: the model was saved with a SignalGenerator made of "
                          "lambdas"), err
    assert "pass --generator MODULE:ATTR" in err and "load(path" not in err


def test_the_library_error_carries_what_the_command_line_needs(plant):
    assert _fit(plant, "--delta", "2,0") == 0
    from momentmatch.errors import ObjectNeeded

    with pytest.raises(ObjectNeeded) as info:
        mm.load(plant / "model" / "reduced_model")
    assert info.value.loc == ('generator',) and info.value.references == ("my_plant:generator",)
    assert "allow_imports=True" in str(info.value)  # Python advice, for Python callers
