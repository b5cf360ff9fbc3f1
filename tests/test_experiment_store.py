"""The results database: ours or refused untouched; one row per (configuration, seed)."""

from __future__ import annotations

import os
import platform
import sqlite3
import subprocess
import sys

import pytest

from guidance.experiment.store import RUN_COLUMNS, Store
from guidance.experiment.sweep import ExperimentError, sweep_from_dict


def _sweep():
    return sweep_from_dict({"runs": 2, "axes": {"planner.lambda2": [0, 5]}}, "s.yaml")


def _row(h, seed, energy=11.0 + 1.0 / 3.0):
    row = {c: 0.0 for c in RUN_COLUMNS}
    row.update(config_hash=h, seed=seed, energy_wh=energy, error_m_per_target=[0.1, 1.0 / 7.0],
               observed_pct=[50.0, 12.5], all_observed=1, lost_at_end=0, plans=100,
               host="here")
    return row


@pytest.mark.unit
def test_rows_once_and_exact_round_trip(tmp_path):
    db = tmp_path / "r.sqlite"
    sw = _sweep()
    h = sw.configs[0].hash
    with Store.open(db) as st:
        st.add_sweep(sw, "guidance experiment s.yaml", "test")
        assert st.insert_run(_row(h, 0))
        assert not st.insert_run(_row(h, 0, energy=99.0))           # never a second row
        assert st.insert_run(_row(h, 1))
        assert st.done_seeds(h) == {0, 1}
    with Store.open(db, readonly=True) as st:
        rows = st.rows(h)
        assert [r["seed"] for r in rows] == [0, 1]
        assert rows[0]["energy_wh"] == 11.0 + 1.0 / 3.0                # bit for bit
        assert rows[0]["error_m_per_target"] == [0.1, 1.0 / 7.0]
        assert st.count([h], 1) == 1 and st.count([h], 2) == 2
        assert [c["hash"] for c in st.configs()] == [h]
        assert len(st.sweeps()) == 1
    assert not (tmp_path / "r.sqlite-wal").exists()                  # one file when closed


@pytest.mark.unit
def test_not_sqlite_is_refused_untouched(tmp_path):
    db = tmp_path / "notes.txt"
    db.write_bytes(b"my thesis, do not overwrite\n" * 10)
    before = db.read_bytes()
    for readonly in (False, True):
        with pytest.raises(ExperimentError, match="not an SQLite database"):
            Store.open(db, readonly=readonly)
    with pytest.raises(ExperimentError, match="not an SQLite database"):
        Store.check(db)
    assert db.read_bytes() == before


@pytest.mark.unit
def test_foreign_sqlite_is_refused_untouched(tmp_path):
    db = tmp_path / "other.sqlite"
    conn = sqlite3.connect(db)
    conn.execute("CREATE TABLE accounts (name TEXT, balance REAL)")
    conn.execute("INSERT INTO accounts VALUES ('a', 1.0)")
    conn.commit()
    conn.close()
    before = db.read_bytes()
    with pytest.raises(ExperimentError, match="something else .tables: accounts"):
        Store.open(db)
    assert db.read_bytes() == before
    assert not (tmp_path / "other.sqlite-wal").exists()


@pytest.mark.unit
def test_newer_schema_missing_and_directory(tmp_path):
    db = tmp_path / "new.sqlite"
    Store.open(db).close()
    conn = sqlite3.connect(db)
    conn.execute("PRAGMA user_version = 99")
    conn.commit()
    conn.close()
    with pytest.raises(ExperimentError, match="newer version"):
        Store.open(db)
    with pytest.raises(ExperimentError, match="no such database"):
        Store.open(tmp_path / "absent.sqlite", readonly=True)
    with pytest.raises(ExperimentError, match="is a directory"):
        Store.open(tmp_path)
    with pytest.raises(ExperimentError, match="does not exist"):
        Store.check(tmp_path / "no" / "dir.sqlite")


@pytest.mark.unit
def test_empty_file_becomes_a_store(tmp_path):
    db = tmp_path / "empty.sqlite"
    db.touch()
    with pytest.raises(ExperimentError, match="an empty database"):
        Store.open(db, readonly=True)                # nothing to read in it yet
    Store.open(db).close()
    assert db.read_bytes()[:16] == b"SQLite format 3\x00"
    with Store.open(db, readonly=True) as st:         # refused above while it was empty
        assert st.sweeps() == [] and st.configs() == [] and st.rows() == []
    Store.check(db)
    with Store.open(db) as st:                       # and it takes rows
        sw = _sweep()
        st.add_sweep(sw, "guidance experiment s.yaml", "test")
        assert st.insert_run(_row(sw.configs[0].hash, 0))


@pytest.mark.unit
def test_database_from_before_the_code_column_is_upgraded(tmp_path):
    db = tmp_path / "old.sqlite"
    Store.open(db).close()
    conn = sqlite3.connect(db)
    conn.execute("ALTER TABLE sweeps DROP COLUMN code")      # the first schema had none
    conn.commit()
    conn.close()
    with Store.open(db) as st:
        st.add_sweep(_sweep(), "again", "test")
        assert st.sweeps()[0]["code"]


@pytest.mark.unit
@pytest.mark.skipif(platform.machine() != "x86_64", reason="OpenBLAS's x86 kernel names")
def test_the_machine_line_names_the_blas_kernels_openblas_picked():
    """A sweep's machine line says which kernels numpy's OpenBLAS runs (its rows change with
    them): OpenBLAS itself is the oracle, told to take Nehalem's by OPENBLAS_CORETYPE."""
    code = "from guidance.experiment.store import machine_description as m; print(m())"
    from threadpoolctl import threadpool_info
    if not any(lib.get("internal_api") == "openblas" for lib in threadpool_info()):
        pytest.skip("numpy's BLAS here is not OpenBLAS")
    line = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, env=dict(os.environ, OPENBLAS_CORETYPE="Nehalem"),
                          timeout=120).stdout.strip()
    blas = line.split("Python ", 1)[1].split(", ", 1)[1].split("; ")
    assert len(blas) == 2                                   # numpy's copy and scipy's
    assert all(b.startswith("openblas ") and b.endswith(" Nehalem") for b in blas), line
