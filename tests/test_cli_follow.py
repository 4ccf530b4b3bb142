"""`momentmatch follow`: a CSV file that another process appends to, followed until the moment converges."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import momentmatch as mm
from momentmatch.follow import GrowingCsv, follow_csv
from processes import interruptible

#: The follow tests' batch twins fit a window of a few periods.
pytestmark = pytest.mark.filterwarnings("ignore::momentmatch.SteadyStateWarning")

PLANT = """
import numpy as np
import momentmatch as mm

S = np.array([[0.0, 0.7], [-0.7, 0.0]])
generator = mm.SignalGenerator(lambda w: S @ w, lambda w: w[:1], np.array([1.0, 0.0]))

def duffing(x, u):
    return np.array([x[1], -x[0] - 0.5 * x[0] ** 3 - 0.8 * x[1] + u[0]])

system = mm.NonlinearSystem(duffing, lambda x, u: x[:1], 2)
"""

#: Appends the rows of full.csv to lab.csv at a fixed rate, each row in two writes (a half-written line between).
WRITER = """
import sys, time
lines = open("full.csv").read().splitlines(keepends=True)
with open("lab.csv", "w") as out:
    out.write(lines[0]); out.flush()
    for k, line in enumerate(lines[1:], 1):
        half = len(line) // 2
        out.write(line[:half]); out.flush()
        if k % 50 == 0:
            time.sleep(0.01)  # the reader sees the half line
        out.write(line[half:]); out.flush()
        if k % 100 == 0:
            time.sleep(float(sys.argv[1]))
"""

TERMS = [[1, 0], [0, 1], [3, 0], [2, 1]]


@pytest.fixture
def lab(tmp_path, monkeypatch):
    """my_plant.py and full.csv (3000 samples from t = 0, noisy) in ``tmp_path``, which is the working folder."""
    (tmp_path / "my_plant.py").write_text(PLANT)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "my_plant", raising=False)
    monkeypatch.chdir(tmp_path)
    import my_plant

    data = mm.collect_data(my_plant.system, my_plant.generator, (0.0, 90.0), 3000, noise_variance=1e-4, rng=1)
    data.to_csv(tmp_path / "full.csv")
    return data, tmp_path


def _follow_command(*flags: str) -> list[str]:
    return [sys.executable, "-m", "momentmatch", "follow", "lab.csv", "--generator", "my_plant:generator",
            "--method", "m1", "--window", "200", *flags]


def _batch_twin(model, data, samples: int):
    """The batch fit of the last window of the ``samples`` read, with the model's terms and scale."""
    rows = slice(samples - 200, samples)
    return mm.PolynomialMoment(terms=model.best_params_["terms"], input_scale=model.input_scale_).fit(
        mm.Dataset(data.t[rows], data.omega[rows], data.z[rows]))


def test_follow_a_file_that_another_process_writes_until_it_converges(lab):
    data, tmp = lab
    (tmp / "writer.py").write_text(WRITER)
    writer = subprocess.Popen([sys.executable, "writer.py", "0.15"], cwd=tmp)
    try:
        time.sleep(0.3)  # the header is written first
        done = subprocess.run(_follow_command("--out", "model", "--idle-timeout", "5"), cwd=tmp,
                              capture_output=True, text=True, timeout=120)
    finally:
        writer.kill()
        writer.wait()
    assert done.returncode == 0, done.stderr
    samples = int(done.stdout.split("converged after ")[1].split(" samples")[0])
    assert 200 < samples < 3000  # before the writer was done
    assert "every monomial independent on the first full window" in done.stderr
    model = mm.load(tmp / "model")
    assert model.converged_ and model.history_[-1, 3] <= model.convergence_tol
    twin = _batch_twin(model, data, samples)
    points = data.omega[::7]
    np.testing.assert_allclose(model.predict(points, check_extrapolation=False),
                               twin.predict(points, check_extrapolation=False), rtol=1e-9, atol=1e-12)


def test_a_half_written_last_line_is_waited_for_and_never_read(lab):
    data, tmp = lab
    lines = (tmp / "full.csv").read_text().splitlines(keepends=True)
    (tmp / "lab.csv").write_text("".join(lines[:301]) + lines[301][:10])  # the header, 300 rows and a half
    reader = GrowingCsv(tmp / "lab.csv")
    assert reader.read().shape == (300, 4)
    assert reader.read().shape == (0, 4)  # the half line is kept back
    with open(tmp / "lab.csv", "a") as out:
        out.write(lines[301][10:])
    np.testing.assert_array_equal(reader.read()[:, 0], [data.t[300]])
    # The whole command on the half-written file: it ends idle, with the 300 complete rows.
    (tmp / "lab.csv").write_text("".join(lines[:301]) + lines[301][:10])
    outcome = follow_csv(tmp / "lab.csv", "my_plant:generator", "m1", 200, tmp / "model",
                         config=_terms_config(tmp), idle_timeout=0.3, poll=0.05)
    assert (outcome.reason, outcome.samples, outcome.written) == ("idle", 300, True)
    np.testing.assert_allclose(mm.load(tmp / "model").predict(data.omega[:50], check_extrapolation=False),
                               _batch_twin(outcome.estimator, data, 300).predict(data.omega[:50],
                                                                                 check_extrapolation=False),
                               rtol=1e-9, atol=1e-12)


def _terms_config(tmp):
    path = tmp / "follow.toml"
    path.write_text(f"[methods.m1]\nterms = {TERMS}\n")
    return path


@pytest.mark.parametrize("stop, status, name", [(signal.SIGINT, 130, "interrupted"),
                                                (signal.SIGTERM, 143, "terminated")])
def test_ctrl_c_and_sigterm_write_the_model_and_exit_130_and_143(lab, stop, status, name):
    _, tmp = lab
    lines = (tmp / "full.csv").read_text().splitlines(keepends=True)
    (tmp / "lab.csv").write_text("".join(lines[:401]))  # a full window, not yet converged, then nothing more
    follow = subprocess.Popen(interruptible(_follow_command("--out", "model", "--idle-timeout", "60")), cwd=tmp,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        seen = ""
        while "fixed from now on" not in seen and follow.poll() is None:  # the first estimate is made
            seen = follow.stderr.readline()
        follow.send_signal(stop)
        _, err = follow.communicate(timeout=60)
    finally:
        follow.kill()
    assert follow.returncode == status, err
    assert f"{name} after 400 samples; wrote model" in err and "Traceback" not in err
    assert mm.load(tmp / "model").best_params_["terms"]


def test_ctrl_c_before_the_first_estimate_writes_nothing(lab, monkeypatch, capsys):
    from momentmatch.cli import main

    _, tmp = lab
    (tmp / "lab.csv").write_text("t,omega_1,omega_2,z_1\n")

    def ctrl_c(self):
        raise KeyboardInterrupt  # as Ctrl-C arrives while the command waits for rows
    monkeypatch.setattr(GrowingCsv, "read", ctrl_c)
    assert main(_follow_command("--out", "model")[3:]) == 130
    assert "interrupted after 0 samples; no estimate yet (0 of --window 200 samples): nothing written" in \
        capsys.readouterr().err
    assert not (tmp / "model").exists()


@pytest.mark.parametrize("window, flags, message", [
    ("1", [], "--window: expected an integer >= 2"),
    ("200", ["--idle-timeout", "0"], "--idle-timeout: expected a positive number of seconds"),
    ("200", ["--period", "-2"], "--period: expected None or a positive number"),
])
def test_bad_flags_give_one_line_naming_the_flag(lab, capsys, window, flags, message):
    from momentmatch.cli import main

    _, tmp = lab
    (tmp / "lab.csv").write_text((tmp / "full.csv").read_text())
    assert main(["follow", "lab.csv", "--generator", "my_plant:generator", "--method", "m1", "--window", window,
                 "--out", "model", *flags]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err


def test_a_generator_without_a_period_asks_for_one(lab, capsys):
    from momentmatch.cli import main

    _, tmp = lab
    (tmp / "lab.csv").write_text((tmp / "full.csv").read_text())
    (tmp / "still.py").write_text("import numpy as np\nimport momentmatch as mm\n"
                                  "generator = mm.SignalGenerator(lambda w: 0 * w, lambda w: w[:1], np.ones(2))\n")
    assert main(["follow", "lab.csv", "--generator", "still:generator", "--method", "m1", "--window", "200",
                 "--out", "model"]) == 2
    assert "--period: the generator still:generator has no period" in capsys.readouterr().err


def test_a_file_that_shrinks_is_refused(lab):
    _, tmp = lab
    lines = (tmp / "full.csv").read_text().splitlines(keepends=True)
    (tmp / "lab.csv").write_text("".join(lines[:50]))
    reader = GrowingCsv(tmp / "lab.csv")
    reader.read()
    (tmp / "lab.csv").write_text("".join(lines[:10]))
    with pytest.raises(mm.ValidationError, match="became shorter"):
        reader.read()


def test_crlf_lines_split_between_reads_and_a_byte_order_mark(tmp_path):
    path = tmp_path / "lab.csv"
    path.write_bytes("\ufefft [s],omega_1,omega_2,y (V)\r\n0.0,1.0,0.0,0.5\r".encode())
    reader = GrowingCsv(path)
    assert reader.read().shape == (0, 4)  # the CR may be half of a CRLF: the row waits for what follows
    assert reader.header == ["t", "omega_1", "omega_2", "z_1"] and reader.units == {"t": "s", "y": "V"}
    with open(path, "ab") as out:
        out.write(b"\n0.1,0.9,0.1,x\r\n")
    with pytest.raises(mm.ValidationError, match=r"lab.csv, line 3, column z_1: expected a finite number, got 'x'"):
        reader.read()  # row 1 of this read is line 2, which ended in the earlier one


def test_rows_that_the_window_refuses_name_the_rows_and_keep_the_estimate(lab):
    data, tmp = lab
    lines = (tmp / "full.csv").read_text().splitlines(keepends=True)
    (tmp / "lab.csv").write_text("".join(lines[:601]))

    def then_a_row_from_the_past(estimator, samples):  # after the first read: time runs back
        if samples == 600:
            with open(tmp / "lab.csv", "a") as out:
                out.write(lines[5])
    with pytest.raises(mm.ValidationError, match=r"lab.csv, rows 601 to 601: t: expected increasing sample times"
                                                 r".*; the window's estimate before this was written to .*model"):
        follow_csv(tmp / "lab.csv", "my_plant:generator", "m1", 200, tmp / "model", config=_terms_config(tmp),
                   idle_timeout=5.0, poll=0.05, trajectory_rtol=None, on_rows=then_a_row_from_the_past)
    assert mm.load(tmp / "model").__sklearn_is_fitted__()


def test_m2_from_config_on_a_european_file_equals_the_batch_fit_and_says_where_sigma_came_from(lab, capsys):
    from momentmatch.cli import main

    data, tmp = lab
    rows = ["t [s];omega_1;omega_2;y [V]"] + [";".join(repr(float(v)).replace(".", ",") for v in row)
                                              for row in np.column_stack([data.t, data.omega, data.z])]
    (tmp / "lab.csv").write_text("\n".join(rows) + "\n")
    (tmp / "m2.toml").write_text("[methods.m2]\nsigmas = [1.0]\ngammas = [1e-6]\n")
    assert main(["follow", "lab.csv", "--generator", "my_plant:generator", "--method", "m2", "--window", "200",
                 "--config", "m2.toml", "--out", "model", "--delimiter", ";", "--decimal", ",",
                 "--idle-timeout", "0.2"]) == 0
    captured = capsys.readouterr()
    assert "KernelMoment: sigma = 1, gamma = 1e-06, from --config" in captured.err
    assert "converged after 3000 samples" in captured.out  # one read: the whole file
    model = mm.load(tmp / "model")
    twin = mm.KernelMoment(sigmas=[1.0], gammas=[1e-6], input_scale=model.input_scale_).fit(
        mm.Dataset(data.t[-200:], data.omega[-200:], data.z[-200:]))
    np.testing.assert_allclose(model.predict(data.omega[::9], check_extrapolation=False),
                               twin.predict(data.omega[::9], check_extrapolation=False), rtol=1e-8, atol=1e-12)


def test_a_bad_cell_mid_run_names_its_line_and_keeps_the_estimate(lab):
    _, tmp = lab
    lines = (tmp / "full.csv").read_text().splitlines(keepends=True)
    (tmp / "lab.csv").write_text("".join(lines[:601]))

    def then_a_bad_cell(estimator, samples):
        if samples == 600:
            with open(tmp / "lab.csv", "a") as out:
                out.write("30.0,0.1,0.2,oops\n")
    with pytest.raises(mm.ValidationError, match=r"lab.csv, line 602, column z_1: expected a finite number, got "
                                                 r"'oops'; the window's estimate before this was written"):
        follow_csv(tmp / "lab.csv", "my_plant:generator", "m1", 200, tmp / "model", config=_terms_config(tmp),
                   idle_timeout=5.0, poll=0.05, on_rows=then_a_bad_cell)
    assert mm.load(tmp / "model").__sklearn_is_fitted__()
