"""`momentmatch fit` and `momentmatch predict` on a user's own plant, against the library."""

import csv
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import momentmatch as mm
from momentmatch.cli import main

PLANT = """
import numpy as np
import momentmatch as mm

S = np.array([[0.0, 0.7], [-0.7, 0.0]])

def s(w):
    return S @ w

def l(w):
    return w[:1]

generator = mm.SignalGenerator(s, l, np.array([1.0, 0.0]))

def duffing(x, u):
    return np.array([x[1], -x[0] - 0.5 * x[0] ** 3 - 0.4 * x[1] + u[0]])

system = mm.NonlinearSystem(duffing, lambda x, u: x[:1], 2)

def delta(xi):
    return np.array([2.0, 0.0])
"""


def write_plant(tmp_path, monkeypatch, n_samples: int):
    """The module my_plant.py (importable) and its measured data lab.csv in ``tmp_path``."""
    (tmp_path / "my_plant.py").write_text(PLANT)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "my_plant", raising=False)
    import my_plant

    data = mm.collect_data(my_plant.system, my_plant.generator, (40.0, 49.0), n_samples, noise_variance=1e-4, rng=1)
    data.to_csv(tmp_path / "lab.csv")
    return my_plant


@pytest.fixture
def plant(tmp_path, monkeypatch):
    return write_plant(tmp_path, monkeypatch, 300), tmp_path


def _read(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


@pytest.mark.parametrize("method, config, figures", [
    ("m1", "[methods.m1]\n", ["fit_moment.png", "fit_residuals.png"]),  # an empty table: the defaults
    ("m2", "[methods.m2]\nn_repeats = 1\n", ["fit_cv.png"]),
    ("m3", '[methods.m3]\nmax_iter = 20\n[methods.m3.search]\nkind = "glisr"\nbudget = 3\nn_initial = 2\n'
           "[methods.m3.search.space]\nlayers = [2]\nwidths = [8]\n", ["fit_trials.png"]),
])
def test_fit_then_predict_equals_the_library(plant, capsys, method, config, figures):
    module, tmp = plant
    (tmp / "fit.toml").write_text(config)
    out = tmp / "model"
    assert main(["fit", str(tmp / "lab.csv"), "--generator", "my_plant:generator", "--method", method,
                 "--delta", "2,0", "--config", str(tmp / "fit.toml"), "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    report = (out / "fit_report.html").read_text()
    assert all((out / name).stat().st_size > 1000 and name in report for name in figures)

    params = mm.load(out).get_params(deep=False)
    library = type(mm.load(out))(**params).fit(mm.Dataset.from_csv(tmp / "lab.csv", generator=module.generator))
    query = mm.simulate(module.system, module.generator, np.linspace(60.0, 65.0, 40)).omega
    with open(tmp / "omega.csv", "w", newline="") as fh:
        csv.writer(fh).writerows([["omega_1", "omega_2"]] + [[repr(float(v)) for v in row] for row in query])
    assert main(["predict", str(out), "--omega", str(tmp / "omega.csv"), "--out", str(tmp / "y.csv")]) == 0
    header, table = _read(tmp / "y.csv")
    assert header == ["omega_1", "omega_2", "y_hat_1"]
    assert np.array_equal(table[:, :2], query) and np.array_equal(table[:, 2:], library.predict(query))

    with_std = ["predict", str(out), "--omega", str(tmp / "omega.csv"), "--out", str(tmp / "y_std.csv"), "--std"]
    if method == "m3":  # GLIS-r keeps one network: no spread, and the page says so
        _one_line_error(capsys, with_std, "one network")
        assert "no band: " in report
    else:
        assert main(with_std) == 0
        header, table = _read(tmp / "y_std.csv")
        assert header == ["omega_1", "omega_2", "y_hat_1", "y_std_1"]
        mean, std = library.predict(query, return_std=True)
        assert np.array_equal(table[:, 2:3], mean) and np.array_equal(table[:, 3:], std) and np.all(std > 0)
        assert "95% band" in report

    rom = mm.load(out / "reduced_model", allow_imports=True)
    assert rom.delta(query[0]).tolist() == [2.0, 0.0] and rom.generator.s is module.s
    assert np.array_equal(rom.steady_state_output(query), library.predict(query))


def test_a_delta_reference_is_kept(plant):
    module, tmp = plant
    out = tmp / "model"
    assert main(["fit", str(tmp / "lab.csv"), "--generator", "my_plant:generator", "--method", "m1",
                 "--delta", "my_plant:delta", "--out", str(out)]) == 0
    assert mm.load(out / "reduced_model", allow_imports=True).delta is module.delta


def _one_line_error(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("momentmatch: error: ") and "\n" not in err and message in err, err


def test_fit_and_predict_errors_are_one_line(plant, capsys):
    _, tmp = plant
    lab = str(tmp / "lab.csv")
    (tmp / "bad.csv").write_text("time,omega_1,omega_2,z_1\n0,1,0,0\n")
    (tmp / "a_file").write_text("x")
    fit = ["fit", lab, "--method", "m1", "--out", str(tmp / "m")]
    _one_line_error(capsys, ["fit", str(tmp / "missing.csv"), "--generator", "my_plant:generator", "--method", "m1",
                             "--out", str(tmp / "m")], "missing.csv")
    _one_line_error(capsys, ["fit", str(tmp / "bad.csv"), "--generator", "my_plant:generator", "--method", "m1",
                             "--out", str(tmp / "m")], "bad.csv")
    _one_line_error(capsys, fit + ["--generator", "no_such_module:gen"], "--generator: cannot import module")
    _one_line_error(capsys, fit + ["--generator", "my_plant:s"], "--generator: 'my_plant:s' is a function")
    _one_line_error(capsys, ["fit", lab, "--method", "m1", "--generator", "my_plant:generator", "--out",
                             str(tmp / "a_file")], "--out: ")
    _one_line_error(capsys, fit + ["--generator", "my_plant:generator", "--delta", "1,x"], "--delta: expected")
    (tmp / "fit.toml").write_text("[methods.m1]\ndegre = 2\n")
    _one_line_error(capsys, fit + ["--generator", "my_plant:generator", "--config", str(tmp / "fit.toml")],
                    "methods.m1.degre: not a parameter")
    _one_line_error(capsys, ["predict", str(tmp / "nowhere"), "--omega", lab, "--out", str(tmp / "y.csv")],
                    "MODEL: ")
    assert main(fit + ["--generator", "my_plant:generator"]) == 0
    _one_line_error(capsys, ["predict", str(tmp / "m"), "--omega", str(tmp / "bad.csv"), "--out",
                             str(tmp / "nowhere" / "y.csv")], "does not exist")
    (tmp / "w.csv").write_text("omega_2,z\n1,2\n")
    _one_line_error(capsys, ["predict", str(tmp / "m"), "--omega", str(tmp / "w.csv"), "--out", str(tmp / "y.csv")],
                    "header lacks omega_1")


def test_predict_far_from_the_data_warns_in_one_line(plant, capsys):
    _, tmp = plant
    assert main(["fit", str(tmp / "lab.csv"), "--generator", "my_plant:generator", "--method", "m1",
                 "--out", str(tmp / "m")]) == 0
    (tmp / "far.csv").write_text("omega_1,omega_2\n50,0\n")
    command = [str(Path(sys.executable).parent / "momentmatch"), "predict", str(tmp / "m"), "--omega",
               str(tmp / "far.csv"), "--out", str(tmp / "y.csv")]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    err = done.stderr.strip()
    assert err.startswith("momentmatch: warning: PolynomialMoment.predict: 100% of the 1 states") and "\n" not in err


def _command(*args) -> list[str]:
    return [str(Path(sys.executable).parent / "momentmatch"), *args]


def _no_pythonpath() -> dict:
    return {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


def test_the_readmes_command_runs_beside_the_users_module(plant, monkeypatch):
    """MODULE:ATTR imports from the working folder first, as python -m does: no PYTHONPATH needed.

    The `momentmatch` script's sys.path[0] is its own folder; here the module's folder
    is on no sys.path entry either, only the working folder.
    """
    _, tmp = plant
    lab = tmp / "lab"
    lab.mkdir()
    (lab / "lab_plant.py").write_text(PLANT)
    (tmp / "lab.csv").rename(lab / "lab.csv")
    monkeypatch.chdir(lab)
    monkeypatch.delitem(sys.modules, "lab_plant", raising=False)
    assert str(lab) not in sys.path and "" not in sys.path
    assert main(["fit", "lab.csv", "--generator", "lab_plant:generator", "--method", "m1", "--delta", "design",
                 "--out", "model"]) == 0
    assert (lab / "model" / "reduced_model" / "model.json").exists()
    assert str(lab) not in sys.path  # only for the import: the user's folder shadows nothing afterwards
    umask = os.umask(0)
    os.umask(umask)
    assert (lab / "model").stat().st_mode & 0o777 == 0o777 & ~umask  # as mkdir makes it, not mkdtemp's 0700
    assert [p.name for p in lab.iterdir() if p.name.endswith(".partial")] == []


def test_sigterm_stops_a_fit_and_leaves_no_folder_behind(tmp_path, monkeypatch):
    """As a CI timeout or `kill` sends it, to the whole process group."""
    write_plant(tmp_path, monkeypatch, 3000)  # an M2 fit of many seconds
    before = {p.name for p in tmp_path.iterdir()}
    with subprocess.Popen(_command("fit", "lab.csv", "--generator", "my_plant:generator", "--method", "m2",
                                   "--out", "model"), cwd=tmp_path, env=_no_pythonpath(), start_new_session=True,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as proc:
        first = proc.stderr.readline()  # its first progress line: the fit runs
        os.killpg(proc.pid, signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, first + err
    assert err.strip().endswith("momentmatch: terminated") and "Traceback" not in first + err
    assert {p.name for p in tmp_path.iterdir()} - {"__pycache__"} == before - {"__pycache__"}  # no model, no .partial


def test_a_european_export_with_units_reads_with_two_flags(plant, capsys):
    """A lab's header with units, ';' between cells and decimal commas."""
    _, tmp = plant
    data = mm.Dataset.from_csv(tmp / "lab.csv")
    table = np.column_stack((data.t, data.omega, data.z))
    lines = ["t [s];omega_1 [-];omega_2 [-];y (V)"] + [";".join(repr(float(v)).replace(".", ",") for v in row)
                                                       for row in table]
    (tmp / "eu.csv").write_text("\n".join(lines) + "\n")
    read = mm.Dataset.from_csv(tmp / "eu.csv", delimiter=";", decimal=",")
    assert np.array_equal(read.t, data.t) and np.array_equal(read.omega, data.omega) and np.array_equal(read.z, data.z)
    assert read.units == {"t": "s", "omega_1": "-", "omega_2": "-", "z_1": "V"} and read.label("t") == "t [s]"
    read.to_csv(tmp / "back.csv")
    assert (tmp / "back.csv").read_text().splitlines()[0] == "t [s],omega_1 [-],omega_2 [-],z_1 [V]"
    assert mm.Dataset.from_csv(tmp / "back.csv").units == read.units
    fit = ["fit", str(tmp / "eu.csv"), "--generator", "my_plant:generator", "--method", "m1", "--out", str(tmp / "m")]
    _one_line_error(capsys, fit, "looks ';'-delimited; expected commas, as in 't,omega_1,omega_2,z_1', or read it "
                                 "with --delimiter ';' (and --decimal ',' if its numbers have decimal commas)")
    _one_line_error(capsys, fit + ["--delimiter", ";"], "eu.csv, line 2, column t [s]: expected a finite number, got "
                                                        f"{repr(float(data.t[0])).replace('.', ',')!r}; if the file's "
                                                        "numbers have decimal commas, read it with --decimal ','")
    assert main(fit + ["--delimiter", ";", "--decimal", ","]) == 0
    (tmp / "points.csv").write_text(lines[0].replace("t [s]", "experiment [-];t [s]") + "\n0;" + lines[1] + "\n0;"
                                    + lines[2].replace(",", ".", 1) + "\n")
    _one_line_error(capsys, ["fit", str(tmp / "points.csv"), "--generator", "my_plant:generator", "--method", "m1",
                             "--out", str(tmp / "p"), "--delimiter", ";", "--decimal", ","],
                    "with --decimal ',' a point is no decimal mark")
    np.testing.assert_array_equal(mm.load(tmp / "m").coef_, mm.PolynomialMoment().fit(data).coef_)


def test_fit_help_says_that_m3_runs_the_fast_search(capsys):
    with pytest.raises(SystemExit):
        main(["fit", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "m3 and m4 use the fast search" in text
    assert "a [methods.m3] table without a [methods.m3.search] table means the paper's GLIS-r" in text
