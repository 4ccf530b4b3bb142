import csv
import io

from momentmatch.study.records import COLUMNS, TaskRecord, create_table_sql, from_sql, to_csv, to_sql


def test_sql_round_trip_keeps_every_field():
    record = TaskRecord("s2", "m3", 4, 2**62, "done", 0.95, False, {"hyperparameters": {"L": 2}}, 12.5, 11.0,
                        "tcp://w:1", 1, "a warning", "", 1.7e9)
    assert from_sql(to_sql(record)) == record
    empty = TaskRecord("s2", "m1", 0, 7)
    assert from_sql(to_sql(empty)) == empty and to_sql(empty)[COLUMNS.index("error")] is None


def test_csv_row_has_one_cell_per_field_and_no_nan():
    record = TaskRecord("s1", "m2", 0, 5, "failed", error="boom")
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=COLUMNS)
    writer.writeheader()
    writer.writerow(to_csv(record))
    (row,) = csv.DictReader(io.StringIO(buffer.getvalue()))
    assert list(row) == list(COLUMNS)
    assert row["fit"] == "" and row["rom_attractive"] == "" and row["error"] == "boom" and row["hyperparameters"] == "{}"
    assert "nan" not in buffer.getvalue().lower()


def test_the_table_schema_derives_from_the_record():
    sql = create_table_sql()
    for name in COLUMNS:
        assert f" {name} " in sql or f"({name} " in sql
    assert "PRIMARY KEY (benchmark, method, run)" in sql


def test_a_fits_csv_of_schema_6_reads_with_the_bands_unknown(tmp_path):
    from momentmatch.study.records import SCHEMA_6_LAST, read_fits_csv

    record = TaskRecord("s2", "m1", 0, 5, "done", fit=0.96, band_coverage=0.95, band_reliability={"0.95": 0.95},
                        std_per_error=1.2)
    old = COLUMNS[:COLUMNS.index(SCHEMA_6_LAST) + 1]
    with open(tmp_path / "fits.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=old, extrasaction="ignore")
        writer.writeheader()
        writer.writerow(to_csv(record))
    ((_, back),) = read_fits_csv(tmp_path / "fits.csv")
    assert back.fit == 0.96 and back.band_coverage is None and back.band_reliability == {} and back.std_per_error is None
