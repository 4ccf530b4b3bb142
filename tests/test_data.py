import numpy as np
import pytest

import momentmatch as mm
from closed_forms import make_lti


def test_q_for_a_system_that_is_not_strictly_proper():
    case = make_lti(strictly_proper=False)
    data = mm.collect_data(case.system, case.generator, (1.0, 2.0), n_samples=20)
    assert data.q.shape == (20, 3)
    np.testing.assert_allclose(data.q[:, 2], data.omega[:, 0])  # (w, l(w)) with l(w) = w1


def test_csv_round_trip(tmp_path, lti):
    data = mm.collect_data(lti.system, lti.generator, (30, 35), 40, noise_variance=0.01, rng=0)
    path = tmp_path / "measured.csv"
    data.to_csv(path)
    assert path.read_text().splitlines()[0] == "t,omega_1,omega_2,z_1"
    back = mm.Dataset.from_csv(path, generator=lti.generator)
    np.testing.assert_array_equal(back.t, data.t)
    np.testing.assert_array_equal(back.omega, data.omega)
    np.testing.assert_array_equal(back.z, data.z)


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "the file is empty"),
        ("time,omega_1,z_1\n0,1,2\n", "header has no 't' column"),
        ("t,z_1\n0,1\n", "header has no omega_1 column"),
        ("t,omega_1\n0,1\n", "header has no z_1 column"),
        ("t,omega_1,z_1\n0,1,abc\n", "bad.csv, line 2, column z_1: expected a finite number, got 'abc'"),
        ("t,omega_1,z_1\n0,1\n", "line 2: expected 3 cells, got 2"),
        ("t,omega_1,z_1\n0,1,2\n1,1,2\n1,1,2\n",
         "bad.csv, line 4: expected strictly increasing times within an experiment, but t = 1.0 does not exceed t = 1.0 on line 3"),
        ("t,omega_1,z_1\n48.9886,1,2\n48.9887,1,2\n48.9887,1,2\n",  # its shortest exact form, as the file has it
         "line 4: expected strictly increasing times within an experiment, but t = 48.9887 does not exceed t = "
         "48.9887 on line 3"),
        ("t,omega_1,z_1\n0,1,nan\n", "bad.csv, line 2, column z_1: expected a finite number, got 'nan'"),
        ("t,omega_1,omega_3,z_1\n0,1,2,3\n", r"column omega_2 is missing \(the header has omega_3\)"),
        ("t,omega_2,z_1\n0,1,2\n", "column omega_1 is missing"),
        ("t,omega_1,omega_1,z_1\n0,1,2,3\n", r"column 'omega_1' appears twice \(columns 2 and 3\)"),
        ("t,omega_1,temperature,z_1\n0,1,2,3\n", "unknown column 'temperature'"),
        ("t;omega_1;z_1\n0;1;2\n", "looks ';'-delimited; expected commas"),
    ],
)
def test_from_csv_errors(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(mm.ValidationError, match=message) as info:
        mm.Dataset.from_csv(path)
    assert "array(" not in str(info.value) and "np.float64" not in str(info.value)


def test_from_csv_reads_columns_by_name_and_accepts_a_byte_order_mark(tmp_path):
    path = tmp_path / "excel.csv"
    path.write_text("z_1,omega_2,t,omega_1\n5,20,0,10\n6,21,1,11\n", encoding="utf-8-sig")
    data = mm.Dataset.from_csv(path)
    np.testing.assert_array_equal(data.t, [0, 1])
    np.testing.assert_array_equal(data.omega, [[10, 20], [11, 21]])  # omega_1 first, whatever the file order
    np.testing.assert_array_equal(data.z, [[5], [6]])


def test_from_csv_names_the_file_when_the_generator_does_not_match(tmp_path, lti):
    path = tmp_path / "one_state.csv"
    path.write_text("t,omega_1,z_1\n0,1,2\n")
    with pytest.raises(mm.ValidationError, match=r"one_state.csv: omega: expected 2 columns \(the generator's d_omega\)"):
        mm.Dataset.from_csv(path, generator=lti.generator)


@pytest.mark.parametrize(
    "t, omega, z, message",
    [
        ([0, 1, 2], [[1, 0], [0, 1]], [1, 2, 3], "omega: expected 3 rows"),
        ([0, 1, 2], [[1, 0], [0, 1], [1, 1]], [1, 2], "z: expected 3 rows"),
        ([0, 2, 1], [[1, 0], [0, 1], [1, 1]], [1, 2, 3], "t: expected strictly increasing"),
        ([0, 1, 2], [[1, 0], [np.nan, 1], [1, 1]], [1, 2, 3], "omega: expected finite values"),
        ([0, 1, 2], [[1, 0], [0, 1], [1, 1]], [1, np.inf, 3], "z: expected finite values"),
        ([[0, 1, 2]], [[1, 0], [0, 1], [1, 1]], [1, 2, 3], "t: expected a 1-D array"),
        ([], np.zeros((0, 2)), [], "t: expected at least one sample"),
    ],
)
def test_dataset_validation(t, omega, z, message):
    with pytest.raises(mm.ValidationError, match=message):
        mm.Dataset(t, omega, z)


def test_dataset_checks_generator(lti):
    with pytest.raises(mm.ValidationError, match="omega: expected 2 columns"):
        mm.Dataset([0, 1], [[1, 0, 0], [0, 1, 0]], [1, 2], generator=lti.generator)
    with pytest.raises(mm.ValidationError, match="generator: a SignalGenerator is needed to build q"):
        mm.Dataset([0, 1], [[1, 0], [0, 1]], [1, 2], strictly_proper=False)


def test_dataset_does_not_freeze_the_callers_arrays():
    t = np.array([0.0, 1.0])
    mm.Dataset(t, [[1, 0], [0, 1]], [1, 2])
    t[0] = -1.0  # still writable


def test_complex_values_are_refused_not_truncated():
    with pytest.raises(mm.ValidationError, match="omega: expected real numbers, got complex values"):
        mm.Dataset([0.0, 1.0], np.array([[1.0 + 1j], [2.0]]), [1.0, 2.0])
