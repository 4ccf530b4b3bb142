"""CSV files of numbers: np.loadtxt's fast path reads what the cell-by-cell path reads, which names a bad cell."""

import numpy as np
import pytest

import momentmatch as mm
from momentmatch.csv_io import CsvTable


def _table(tmp_path, text, delimiter=",", name="f.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8", newline="")
    return CsvTable(path, "a header", delimiter)


def _both(table, numbers, integers=(), decimal="."):
    fast = table._parsed(list(numbers), list(integers), decimal)
    slow = table._cell_by_cell(list(numbers), list(integers), decimal)
    return fast, slow


def test_the_fast_path_reads_every_float_bit_for_bit_as_float_does(tmp_path):
    rng = np.random.default_rng(0)
    values = np.concatenate([rng.standard_normal(500) * 10.0 ** rng.integers(-300, 300, 500),
                             [0.0, -0.0, 5e-324, 1.7976931348623157e308, 0.1, 1 / 3]])
    rows = [f"{k},{float(v)!r},{-float(v)!r}" for k, v in enumerate(values)]
    table = _table(tmp_path, "experiment,a,b\n" + "\n".join(rows) + "\n")
    fast, slow = _both(table, [1, 2], [0])
    assert fast is not None
    for f, s in zip(fast, slow):
        np.testing.assert_array_equal(f, s)
    assert fast[0].view(np.int64).tolist() == slow[0].view(np.int64).tolist()  # -0.0 too
    assert fast[1][:, 0].tolist() == list(range(values.size))


@pytest.mark.parametrize("text, delimiter, decimal", [
    ("t,x\r\n0,1.5\r\n1,2\r\n", ",", "."),  # Windows line ends
    ("t,x\r0,1.5\r1,2\r", ",", "."),  # a lone CR, as old Mac exports end lines
    ("t,x\n\n0,1.5\n\n1,2\n\n", ",", "."),  # blank lines
    ('"t","x"\n"0"," 1.5 "\n1,+2\n', ",", "."),  # quotes and spaces
    ("t;x\n0;1,5\n1;2e-3\n", ";", ","),  # decimal commas
    ("t\tx\n0\t1.5\n1\t.5\n", "\t", "."),
])
def test_the_two_paths_agree_on_well_formed_files(tmp_path, text, delimiter, decimal):
    fast, slow = _both(_table(tmp_path, text, delimiter), [0, 1], decimal=decimal)
    assert fast is not None
    np.testing.assert_array_equal(fast[0], slow[0])


def test_a_well_formed_file_is_not_read_cell_by_cell(tmp_path, monkeypatch):
    table = _table(tmp_path, "t,x\n" + "".join(f"{k},{k / 7!r}\n" for k in range(1000)))
    monkeypatch.setattr(CsvTable, "_cell_by_cell", lambda *a: pytest.fail("read cell by cell"))
    floats, ints = table.read([0, 1])
    assert floats.shape == (1000, 2) and ints.shape == (1000, 0) and floats[7, 1] == 1.0


def test_what_only_python_reads_is_read_cell_by_cell(tmp_path):
    """np.loadtxt refuses underscores in numbers, which float accepts: the file is read as before."""
    table = _table(tmp_path, "t,x\n0,1_000\n1,2\n")
    assert table._parsed([0, 1], [], ".") is None
    np.testing.assert_array_equal(table.read([0, 1])[0], [[0.0, 1000.0], [1.0, 2.0]])


@pytest.mark.parametrize("text, decimal, message", [
    ("t,x\n0,1\n1,abc\n", ".", "f.csv, line 3, column x: expected a finite number, got 'abc'"),
    ("t,x\n0,1\n\n1,inf\n", ".", "f.csv, line 4, column x: expected a finite number, got 'inf'"),
    ("t,x\n0,1\n1\n", ".", "f.csv, line 3: expected 2 cells, got 1"),
    ("t,x\n0,1\n   \n", ".", "f.csv, line 3: expected 2 cells, got 1"),
    ('t,x\n0,"1,5"\n', ".", "expected a finite number, got '1,5'; if the file's numbers have decimal commas, read "
                            "it with decimal=','"),
    ("t;x\n0;1,5\n1;1.000,5\n", ",", "line 3, column x: expected a finite number, got '1.000,5'; with decimal=','"),
])
def test_a_bad_cell_is_named_by_its_line_and_column(tmp_path, text, decimal, message):
    table = _table(tmp_path, text, ";" if text.startswith("t;") else ",")
    with pytest.raises(mm.ValidationError) as info:
        table.read([0, 1], decimal=decimal)
    assert message in str(info.value)
    assert info.value.settings == ({"decimal": ","} if "decimal=" in message else {})


@pytest.mark.parametrize("cell", ["1.0", "1e0", "x", "99999999999999999999"])
def test_an_integer_column_takes_integers_only(tmp_path, cell):
    table = _table(tmp_path, f"experiment,t\n0,0\n{cell},1\n")
    with pytest.raises(mm.ValidationError, match=f"line 3, column experiment: expected an integer, got '{cell}'"):
        table.read([1], [0])


def test_lines_count_blank_lines_and_quoted_cells_that_span_lines(tmp_path):
    table = _table(tmp_path, '"t","x\nnote"\n0,1\n\n1,2\n')
    assert table.header == ["t", "x\nnote"]
    assert [table.line(k) for k in range(table.n_rows)] == [3, 5]
    np.testing.assert_array_equal(table.read([0, 1])[0], [[0.0, 1.0], [1.0, 2.0]])


def test_a_header_alone_has_no_rows_and_an_empty_file_is_refused(tmp_path):
    table = _table(tmp_path, "t,x\n\n")
    assert table.n_rows == 0 and table.read([0, 1])[0].shape == (0, 2)
    with pytest.raises(mm.ValidationError, match="f.csv, line 2: expected 2 cells, got 1"):
        _table(tmp_path, "t,x\n   \n").read([0, 1])  # a line of blanks is a row of one cell
    with pytest.raises(mm.ValidationError, match="f.csv: expected a header, the file is empty"):
        _table(tmp_path, "")


def test_a_dataset_of_many_rows_reads_back_bit_for_bit(tmp_path, lti):
    data = mm.collect_data(lti.system, lti.generator, (30.0, 40.0), 20_000, noise_variance=1e-4, rng=0)
    two = mm.Dataset.concatenate([data, data])
    path = tmp_path / "d.csv"
    two.to_csv(path)
    back = mm.Dataset.from_csv(path, generator=lti.generator)
    for name in ("t", "omega", "z", "experiment"):
        np.testing.assert_array_equal(getattr(back, name), getattr(two, name))
