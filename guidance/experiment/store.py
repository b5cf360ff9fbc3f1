"""The results database (stdlib ``sqlite3``): one row per run, keyed by (configuration, seed).

Tables: ``configs`` (the full resolved Config of each identity, as JSON, plus the columns the
report groups by), ``runs`` (the per-run metrics of SPEC "Metrics per run", committed one by
one as each run finishes), ``sweeps`` (one row per ``guidance experiment`` invocation: file,
command, machine) and ``meta``. The file carries an SQLite ``application_id`` so that a
database of something else is recognised and never written to. WAL journal while a sweep
runs (a reader can render a report meanwhile); back to a single file when the store closes.

Columns of ``runs`` that are functions of (configuration, seed) alone, bit for bit on any
executor: ``DETERMINISTIC``. The timing columns (``plan_ms_*``, ``cpu_s``, ``wall_s``) and
``host`` are measurements of the machine, not results.
"""

from __future__ import annotations

import json
import os
import platform
import socket
import sqlite3
import subprocess
import sys
import time
from importlib.metadata import version
from pathlib import Path

from guidance.config import identity_dict
from guidance.experiment.sweep import ExperimentError, Sweep, SweepConfig

APP_ID = 0x46564558            # "FVEX": fovtrack experiment
SCHEMA_VERSION = 1
SQLITE_MAGIC = b"SQLite format 3\x00"

DETERMINISTIC = ("energy_wh", "error_m_mean", "error_m_per_target", "observed_pct",
                 "observed_pct_mean", "all_observed", "lost_at_end", "plans")
TIMING = ("plan_ms_mean", "plan_ms_median", "plan_ms_max", "cpu_s", "wall_s", "host")
RUN_COLUMNS = ("config_hash", "seed", *DETERMINISTIC, *TIMING, "finished_unix")
JSON_COLUMNS = ("error_m_per_target", "observed_pct")

_SCHEMA = f"""
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE configs (
    hash TEXT PRIMARY KEY, config_json TEXT NOT NULL, mode TEXT NOT NULL,
    planner TEXT NOT NULL, n_targets INTEGER NOT NULL, altitude_m REAL NOT NULL,
    lambda1 REAL NOT NULL, lambda2 REAL NOT NULL, label TEXT NOT NULL);
CREATE TABLE runs (
    config_hash TEXT NOT NULL REFERENCES configs(hash), seed INTEGER NOT NULL,
    energy_wh REAL NOT NULL, error_m_mean REAL NOT NULL, error_m_per_target TEXT NOT NULL,
    observed_pct TEXT NOT NULL, observed_pct_mean REAL NOT NULL,
    all_observed INTEGER NOT NULL, lost_at_end INTEGER NOT NULL, plans INTEGER NOT NULL,
    plan_ms_mean REAL, plan_ms_median REAL, plan_ms_max REAL, cpu_s REAL, wall_s REAL,
    host TEXT, finished_unix REAL,
    PRIMARY KEY (config_hash, seed));
CREATE TABLE sweeps (
    id INTEGER PRIMARY KEY, name TEXT NOT NULL, file TEXT NOT NULL, runs INTEGER NOT NULL,
    config_hashes TEXT NOT NULL, command TEXT NOT NULL, executor TEXT NOT NULL,
    host TEXT NOT NULL, machine TEXT NOT NULL, code TEXT NOT NULL, started_unix REAL NOT NULL);
PRAGMA application_id = {APP_ID};
PRAGMA user_version = {SCHEMA_VERSION};
"""


def machine_description() -> str:
    """One line about this machine: CPU model, cores, OS, Python and the BLAS kernels."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    blas = blas_description()
    return (f"{cpu}, {os.cpu_count()} logical cores, {platform.system()} "
            f"{platform.release()}, Python {platform.python_version()}"
            + (f", {blas}" if blas else ""))


def blas_description() -> str:
    """numpy's and scipy's BLAS and the kernels each picked for this CPU (``threadpoolctl``),
    e.g. ``openblas 0.3.31.188.0 Haswell; openblas 0.3.30 Haswell``: OpenBLAS picks its
    kernels by the CPU unless ``OPENBLAS_CORETYPE`` pins them, and a run's rows change with
    them (README, "Results"). Only a description: "" when it cannot be had."""
    try:
        import numpy  # noqa: F401  (both loaded, so that the line does not depend on what
        import scipy.linalg  # noqa: F401  the caller happened to import before)
        from threadpoolctl import threadpool_info
        libs = threadpool_info()
    except Exception:             # an old install without threadpoolctl, a BLAS it cannot ask
        return ""
    found = []
    for lib in libs:
        if lib.get("user_api") == "blas":
            text = " ".join(str(lib[k]) for k in ("internal_api", "version", "architecture")
                            if lib.get(k))
            if text not in found:
                found.append(text)
    return "; ".join(found)


def code_version() -> str:
    """The code that ran: the git commit of the source tree (``+dirty`` with local changes to
    the packages), else the installed package version. Recorded per invocation so a report
    can tell when the rows of one configuration come from different code."""
    root = Path(__file__).resolve().parents[2]
    try:
        rev = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=root,
                             capture_output=True, text=True, timeout=5)
        if rev.returncode == 0 and rev.stdout.strip():
            dirty = subprocess.run(["git", "diff", "--quiet", "HEAD", "--", "guidance",
                                    "sim_vehicle", "bridge"], cwd=root, timeout=5).returncode
            return rev.stdout.strip() + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    try:
        return f"fovtrack {version('fovtrack')}"
    except Exception:
        return "unknown"


class Store:
    """An open experiment database. ``Store.open(path)`` checks it is ours first."""

    def __init__(self, conn: sqlite3.Connection, path: str, readonly: bool):
        self.conn = conn
        self.path = path
        self.readonly = readonly

    # ------------------------------------------------------------------ open / close
    @classmethod
    def open(cls, path: str | Path, readonly: bool = False) -> Store:
        """Open (or, unless ``readonly``, create) an experiment database.

        Refuses, with one ``ExperimentError`` line and without writing a byte: a directory,
        a file that is not SQLite, an SQLite database of something else, one of a newer
        schema, and (``readonly``) a missing file.
        """
        p = Path(path)
        if p.is_dir():
            raise ExperimentError(f"{path}: is a directory, not a database file")
        if p.exists():
            try:
                with p.open("rb") as fh:
                    head = fh.read(16)
            except OSError as exc:
                raise ExperimentError(f"{path}: cannot read ({exc.strerror})") from None
            if head and head != SQLITE_MAGIC:
                raise ExperimentError(f"{path}: not an SQLite database; refusing to write "
                                      f"over it (choose another --db)")
        elif readonly:
            raise ExperimentError(f"{path}: no such database")
        elif not p.parent.exists():
            raise ExperimentError(f"{path}: directory {p.parent} does not exist")
        try:
            if readonly:
                conn = sqlite3.connect(f"{p.resolve().as_uri()}?mode=ro", uri=True,
                                       timeout=30.0)
            else:
                conn = sqlite3.connect(str(p), timeout=30.0)
            app_id = conn.execute("PRAGMA application_id").fetchone()[0]
            version = conn.execute("PRAGMA user_version").fetchone()[0]
            tables = [r[0] for r in conn.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name")]
        except sqlite3.Error as exc:
            raise ExperimentError(f"{path}: unreadable database ({exc})") from None
        if app_id == APP_ID:
            if version > SCHEMA_VERSION:
                conn.close()
                raise ExperimentError(f"{path}: written by a newer version (schema {version}, "
                                      f"this one reads {SCHEMA_VERSION})")
        elif app_id == 0 and not tables:
            if readonly:
                conn.close()
                raise ExperimentError(f"{path}: an empty database (no experiment in it)")
            conn.executescript(_SCHEMA)
            conn.execute("INSERT INTO meta VALUES ('format', 'fovtrack experiment results')")
            conn.execute("INSERT INTO meta VALUES ('created_unix', ?)", (repr(time.time()),))
            conn.commit()
        else:
            conn.close()
            what = f"tables: {', '.join(tables[:5])}" if tables else f"application id {app_id}"
            raise ExperimentError(f"{path}: an SQLite database of something else ({what}), "
                                  f"not an experiment database; refusing to write to it")
        if not readonly:
            try:
                cols = {r[1] for r in conn.execute("PRAGMA table_info(sweeps)")}
                if "code" not in cols:          # written before the code version was kept
                    conn.execute("ALTER TABLE sweeps ADD COLUMN code TEXT NOT NULL "
                                 "DEFAULT 'unknown'")
                    conn.commit()
                conn.execute("PRAGMA journal_mode = WAL")
                conn.execute("PRAGMA synchronous = NORMAL")
            except sqlite3.Error as exc:
                conn.close()
                raise ExperimentError(f"{path}: cannot write ({exc})") from None
        conn.row_factory = sqlite3.Row
        return cls(conn, str(path), readonly)

    @classmethod
    def check(cls, path: str | Path) -> None:
        """Raise ``ExperimentError`` unless ``path`` is absent, empty or one of ours."""
        p = Path(path)
        if p.is_file() and p.stat().st_size > 0:
            cls.open(p, readonly=True).close()
        elif not p.exists() and not p.parent.exists():
            raise ExperimentError(f"{path}: directory {p.parent} does not exist")
        elif p.is_dir():
            raise ExperimentError(f"{path}: is a directory, not a database file")

    def close(self) -> None:
        if not self.readonly:
            try:                      # one self-contained file again (no -wal / -shm)
                self.conn.execute("PRAGMA journal_mode = DELETE")
            except sqlite3.Error:
                pass
        self.conn.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------------ writes
    def add_sweep(self, sweep: Sweep, command: str, executor: str) -> None:
        """Register the sweep's configurations (idempotent) and this invocation."""
        with self.conn:
            for sc in sweep.configs:
                self._add_config(sc)
            self.conn.execute(
                "INSERT INTO sweeps (name, file, runs, config_hashes, command, executor, host, "
                "machine, code, started_unix) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (sweep.name, sweep.path, sweep.runs, json.dumps([c.hash for c in sweep.configs]),
                 command, executor, socket.gethostname(), machine_description(), code_version(),
                 time.time()))

    def _add_config(self, sc: SweepConfig) -> None:
        cfg = sc.cfg
        self.conn.execute(
            "INSERT OR IGNORE INTO configs VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (sc.hash, json.dumps(identity_dict(cfg), sort_keys=True), cfg.mode, cfg.planner.kind,
             cfg.scenario.n_targets, cfg.scenario.altitude_m, cfg.planner.lambda1,
             cfg.planner.lambda2, sc.label))

    def insert_run(self, row: dict) -> bool:
        """Write one finished run and commit; False if (config, seed) was already there."""
        values = [row[c] for c in RUN_COLUMNS]
        for i, c in enumerate(RUN_COLUMNS):
            if c in JSON_COLUMNS:
                values[i] = json.dumps(values[i])
        with self.conn:
            cur = self.conn.execute(
                f"INSERT OR IGNORE INTO runs ({', '.join(RUN_COLUMNS)}) VALUES "
                f"({', '.join('?' * len(RUN_COLUMNS))})", values)
        return cur.rowcount == 1

    # ------------------------------------------------------------------ reads
    def done_seeds(self, config_hash: str) -> set[int]:
        cur = self.conn.execute("SELECT seed FROM runs WHERE config_hash = ?", (config_hash,))
        return {r[0] for r in cur}

    def rows(self, config_hash: str | None = None, max_seed: int | None = None) -> list[dict]:
        """Runs as dicts (JSON columns decoded), ordered by configuration and seed."""
        q, args = "SELECT * FROM runs", []
        where = []
        if config_hash is not None:
            where.append("config_hash = ?")
            args.append(config_hash)
        if max_seed is not None:
            where.append("seed < ?")
            args.append(max_seed)
        if where:
            q += " WHERE " + " AND ".join(where)
        q += " ORDER BY config_hash, seed"
        out = []
        for r in self.conn.execute(q, args):
            d = dict(r)
            for c in JSON_COLUMNS:
                d[c] = json.loads(d[c])
            out.append(d)
        return out

    def configs(self) -> list[dict]:
        """Every configuration with at least one run, with its Config dict and run count."""
        cur = self.conn.execute(
            "SELECT c.*, COUNT(r.seed) AS n_runs FROM configs c JOIN runs r "
            "ON r.config_hash = c.hash GROUP BY c.hash ORDER BY c.mode, c.planner, "
            "c.n_targets, c.altitude_m, c.lambda2 / MAX(c.lambda1, 1e-300), c.hash")
        out = []
        for r in cur:
            d = dict(r)
            d["config"] = json.loads(d.pop("config_json"))
            out.append(d)
        return out

    def sweeps(self) -> list[dict]:
        rows = [dict(r) for r in self.conn.execute("SELECT * FROM sweeps ORDER BY id")]
        for r in rows:
            r.setdefault("code", "unknown")          # databases from before the column
        return rows

    def count(self, hashes: list[str], max_seed: int) -> int:
        n = 0
        for h in hashes:
            n += self.conn.execute("SELECT COUNT(*) FROM runs WHERE config_hash = ? AND "
                                   "seed < ?", (h, max_seed)).fetchone()[0]
        return n


def command_line() -> str:
    """The command as the user typed it (argv), for the record."""
    prog = Path(sys.argv[0]).name
    if prog in ("__main__.py", "-c"):
        prog = "python -m guidance.experiment"
    return " ".join([prog, *sys.argv[1:]])
