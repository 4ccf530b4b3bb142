import sqlite3

import numpy as np
import pytest

import momentmatch as mm
from momentmatch.study.records import TaskRecord
from momentmatch.study.store import SCHEMA_VERSION, ResultStore, StudyMismatchError, start_over

#: The layout that momentmatch 0.1.0 wrote before the record had one definition (schema 1).
SCHEMA_1 = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE runs (
    benchmark TEXT NOT NULL, method TEXT NOT NULL, run INTEGER NOT NULL, seed INTEGER NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('planned', 'running', 'done', 'failed')),
    fit REAL, rom_attractive INTEGER, hyperparameters TEXT, wall_seconds REAL, cpu_seconds REAL,
    worker TEXT, error TEXT, warnings TEXT, attempts INTEGER NOT NULL DEFAULT 0, finished_at REAL,
    PRIMARY KEY (benchmark, method, run)
);
INSERT INTO meta VALUES ('config_hash', 'abc');
INSERT INTO runs VALUES ('s2', 'm1', 0, 11, 'done', 0.96, 0, '{"degree": 5}', 1.5, 1.4, 'w', NULL, NULL, 1, 1.0);
"""


def _plan(n=3):
    return [("s2", "m1", k, 100 + k) for k in range(n)]


def test_records_round_trip_and_counts(tmp_path):
    with ResultStore(tmp_path) as store:
        store.begin_study({"runs": 3}, "h", _plan())
        store.mark_running([("s2", "m1", 0), ("s2", "m1", 1)])
        done = TaskRecord("s2", "m1", 0, 100, "done", 0.9, True, {"degree": 5}, 1.0, 0.9, "w", warnings="w1")
        store.record(done, y_hat=np.ones((4, 1)), t_test=np.arange(4.0), y_test=np.zeros((4, 1)))
        store.record(TaskRecord("s2", "m1", 1, 101, "failed", error="boom"))
        rows = {r.run: r for r in store.rows()}
        assert rows[0].fit == 0.9 and rows[0].attempts == 1 and rows[0].hyperparameters == {"degree": 5}
        assert rows[1].status == "failed" and rows[1].error == "boom"
        assert store.counts() == {"total": 3, "done": 1, "failed": 1, "running": 0, "pending": 1}
        assert [p[2] for p in store.pending()] == [1, 2]
        np.testing.assert_array_equal(store.output("s2", "m1", 0), np.ones(4))
        t, y = store.truth("s2")
        np.testing.assert_array_equal(t, np.arange(4.0))
        with pytest.raises(mm.ValidationError, match="status: expected one of"):
            store.record(TaskRecord("s2", "m1", 2, 102, "ok"))


def test_another_configuration_is_refused_and_start_over_keeps_a_backup(tmp_path):
    with ResultStore(tmp_path) as store:
        store.begin_study({"runs": 3}, "hash-one", _plan())
    with ResultStore(tmp_path) as store, pytest.raises(StudyMismatchError, match="holds a study with another configuration"):
        store.begin_study({"runs": 2}, "hash-two", _plan(2))
    backup = start_over(tmp_path)
    assert backup.exists() and not (tmp_path / "study.sqlite").exists()


def test_a_schema_1_database_is_migrated(tmp_path):
    con = sqlite3.connect(tmp_path / "study.sqlite")
    con.executescript(SCHEMA_1)
    con.close()
    with ResultStore(tmp_path) as store:
        (row,) = store.rows()
        # The degree a schema-1 store recorded was the one asked for: unknown since schema 5.
        assert (row.benchmark, row.fit, row.hyperparameters, row.error, row.tuner) == ("s2", 0.96, {"degree": None}, "", "")
        assert store.meta("schema_version") == str(SCHEMA_VERSION)


def test_a_schema_4_store_forgets_the_requested_m1_degree_and_keeps_the_rest(tmp_path):
    with ResultStore(tmp_path) as store:
        store.begin_study({"name": "x"}, "abc", [("s2", "m1", 0, 11), ("s2", "m2", 0, 11)])
        store.record(TaskRecord("s2", "m1", 0, 11, "done", 0.96, True, {"degree": 5}))
        store.record(TaskRecord("s2", "m2", 0, 11, "done", 0.97, True, {"sigma": 1.5, "gamma": 1e-6}))
        store.set_meta("schema_version", "4")
    with ResultStore(tmp_path) as store:
        assert [r.hyperparameters for r in store.rows()] == [{"degree": None}, {"sigma": 1.5, "gamma": 1e-6}]
        assert [r.fit for r in store.rows()] == [0.96, 0.97]
        assert store.meta("schema_version") == str(SCHEMA_VERSION)
    with ResultStore(tmp_path) as store:  # a schema-5 store is left alone
        store.record(TaskRecord("s2", "m1", 0, 11, "done", 0.96, True, {"degree": 2}))
    with ResultStore(tmp_path) as store:
        assert store.rows()[0].hyperparameters == {"degree": 2}


def test_a_database_of_another_layout_is_refused(tmp_path):
    con = sqlite3.connect(tmp_path / "study.sqlite")
    con.executescript(SCHEMA_1 + "ALTER TABLE runs ADD COLUMN future TEXT;")
    con.close()
    with pytest.raises(mm.ValidationError, match="written by another momentmatch version .*columns future"):
        ResultStore(tmp_path)
    newer = tmp_path / "newer"
    newer.mkdir()
    with ResultStore(newer) as store:
        store.set_meta("schema_version", str(SCHEMA_VERSION + 1))
    with pytest.raises(mm.ValidationError, match=f"schema {SCHEMA_VERSION + 1}.*reads schema {SCHEMA_VERSION}"):
        ResultStore(newer)


def test_open_existing_needs_a_study(tmp_path):
    with pytest.raises(mm.ValidationError, match="folder: .* holds no study"):
        ResultStore.open_existing(tmp_path / "none")
