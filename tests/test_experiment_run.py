"""Running sweeps: identical rows on local processes and on Dask, resume after a kill, failed
runs retried, and the command's one-line errors and --json."""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from guidance.experiment import cli, runner
from guidance.experiment.runner import LocalExecutor, run_one, run_sweep
from guidance.experiment.store import DETERMINISTIC, Store
from guidance.experiment.sweep import load_sweep

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "configs" / "smoke.yaml"
SPEC_KEYS = {"runs_done", "runs_total", "wall_s", "runs_per_s", "configs"}
SPEC_CONFIG_KEYS = {"n_targets", "altitude_m", "lambda1", "lambda2", "runs", "energy_wh_mean",
                    "error_m_mean", "observed_pct_mean", "all_observed_pct"}


def _results(db: Path) -> dict:
    """{(config hash, seed): deterministic columns} straight from the file."""
    conn = sqlite3.connect(db)
    cols = ", ".join(DETERMINISTIC)
    out = {(r[0], r[1]): r[2:] for r in
           conn.execute(f"SELECT config_hash, seed, {cols} FROM runs")}
    n = conn.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    conn.close()
    assert n == len(out)
    return out


class InlineExecutor:
    """A duck-typed executor that runs each task at submit, in this process."""

    workers = 1
    description = "inline"
    kind = "inline"

    def submit(self, fn, *args):
        fut = cf.Future()
        try:
            fut.set_result(fn(*args))
        except Exception as exc:
            fut.set_exception(exc)
        return fut

    wait_any = staticmethod(lambda fs, timeout_s: (set(fs), set()))
    outcome = staticmethod(LocalExecutor.outcome)
    cancel = staticmethod(lambda fut: False)

    def close(self, cancel=False):
        pass


@pytest.fixture(scope="module")
def local_db(tmp_path_factory) -> Path:
    """The smoke sweep on 2 local processes."""
    db = tmp_path_factory.mktemp("local") / "local.sqlite"
    sweep = load_sweep(SMOKE)
    with Store.open(db) as st:
        st.add_sweep(sweep, "test", "local")
        out = run_sweep(sweep, st, sweep.runs, LocalExecutor(2))
    assert out.runs_done == out.runs_total == sweep.n_runs and not out.failures
    return db


@pytest.mark.scenario
def test_dask_cluster_gives_identical_rows(local_db, tmp_path):
    distributed = pytest.importorskip("distributed")
    sweep = load_sweep(SMOKE)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        db = tmp_path / "dask.sqlite"
        with Store.open(db) as st:
            out = run_sweep(sweep, st, sweep.runs, runner.DaskExecutor(cluster.scheduler_address))
        assert out.runs_done == sweep.n_runs and not out.failures
    local, dask = _results(local_db), _results(db)
    assert len(local) == sweep.n_runs
    assert local == dask                                       # bit for bit


@pytest.mark.scenario
def test_in_process_run_matches_the_stored_row(local_db):
    sweep = load_sweep(SMOKE)
    sc = sweep.configs[-1]                                     # two targets
    row = run_one(sc.cfg.to_dict(), 2)
    stored = _results(local_db)[(sc.hash, 2)]
    mine = tuple(json.dumps(row[c]) if isinstance(row[c], list) else row[c]
                 for c in DETERMINISTIC)
    assert mine == stored


def _spec_json(out: str) -> dict:
    doc = json.loads(out.strip().splitlines()[-1])
    assert SPEC_KEYS <= set(doc)
    for c in doc["configs"]:
        assert SPEC_CONFIG_KEYS <= set(c)
    return doc


@pytest.mark.scenario
def test_killed_sweep_resumes_with_every_row_once(tmp_path, capsys):
    psutil = pytest.importorskip("psutil")
    db = tmp_path / "killed.sqlite"
    runs = 12
    cmd = [sys.executable, "-m", "guidance.experiment", "experiment", str(SMOKE), "--runs",
           str(runs), "--workers", "2", "--db", str(db)]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    n, deadline, children = 0, time.monotonic() + 120, []
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                children = psutil.Process(proc.pid).children(recursive=True) or children
            except psutil.NoSuchProcess:
                pass
            if db.exists():
                try:
                    conn = sqlite3.connect(db, timeout=1)
                    n = conn.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
                    conn.close()
                except sqlite3.OperationalError:               # schema not there yet
                    n = 0
            if n >= 6:
                break
            time.sleep(0.02)
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)                  # the driver only: kill -9
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL, "the sweep finished before it could be killed"
    total = 5 * runs
    before = len(_results(db))
    assert 6 <= before < total
    # the orphaned workers notice their driver is gone and leave
    gone, alive = psutil.wait_procs(children, timeout=10)
    for p in alive:                                            # ours, by pid, if they linger
        p.kill()
    assert not alive, "worker processes outlived their driver"

    rc = cli.main(["experiment", str(SMOKE), "--runs", str(runs), "--workers", "2", "--db",
                   str(db), "--json"])
    doc = _spec_json(capsys.readouterr().out)
    assert rc == 0
    assert doc["runs_total"] == total and doc["runs_done"] == total - before
    rows = _results(db)
    assert len(rows) == total                                  # every row exactly once
    assert {s for _, s in rows} == set(range(runs))
    rc = cli.main(["experiment", str(SMOKE), "--runs", str(runs), "--db", str(db), "--json"])
    assert rc == 0 and _spec_json(capsys.readouterr().out)["runs_done"] == 0


def _flaky(config_dict, seed):
    if seed == 1 and config_dict["scenario"]["altitude_m"] == 200.0:
        raise RuntimeError("injected failure")
    return run_one(config_dict, seed)


@pytest.mark.scenario
def test_failed_runs_write_nothing_and_a_rerun_fills_them(tmp_path):
    sweep = load_sweep(SMOKE)
    db = tmp_path / "flaky.sqlite"
    with Store.open(db) as st:
        out = run_sweep(sweep, st, 2, InlineExecutor(), run_fn=_flaky)
        assert len(out.failures) == 2                          # two 200 m configurations
        assert all("injected failure" in f[2] for f in out.failures)
        assert out.runs_total == 2 * len(sweep.configs) - 2
        again = run_sweep(sweep, st, 2, InlineExecutor())
        assert again.runs_done == 2 and again.runs_total == 2 * len(sweep.configs)
    assert len(_results(db)) == 2 * len(sweep.configs)


class _Interrupting(InlineExecutor):
    def __init__(self, after):
        self.after, self.calls = after, 0

    def wait_any(self, fs, timeout_s):
        self.calls += 1
        if self.calls == self.after:
            raise KeyboardInterrupt
        return set(fs), set()


@pytest.mark.scenario
def test_interrupt_keeps_finished_runs(tmp_path):
    sweep = load_sweep(SMOKE)
    with Store.open(tmp_path / "int.sqlite") as st:
        out = run_sweep(sweep, st, 3, _Interrupting(after=2))
        assert out.interrupted
        # window of 4 submitted per round: round 1 stored; the interrupt in round 2 still
        # stores the runs in flight (they were finished)
        assert out.runs_done == out.runs_total == 8
        assert run_sweep(sweep, st, 3, InlineExecutor()).runs_done == 3 * 5 - 8


@pytest.mark.scenario
def test_cli_json_and_report(tmp_path, capsys):
    db, rep = tmp_path / "c.sqlite", tmp_path / "rep"
    rc = cli.main(["experiment", str(SMOKE), "--runs", "2", "--workers", "1", "--db", str(db),
                   "--json", "--report", str(rep)])
    captured = capsys.readouterr()
    doc = _spec_json(captured.out)
    assert rc == 0
    assert doc["runs_done"] == doc["runs_total"] == 10 and len(doc["configs"]) == 5
    assert all(c["runs"] == 2 for c in doc["configs"])
    assert (rep / "README.md").exists() and (rep / "summary.json").exists()
    assert "ETA" in captured.err                               # quiet progress lines


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.unit
def test_bad_input_one_line_nothing_written(tmp_path, capsys, monkeypatch):
    bad = tmp_path / "bad.yaml"
    bad.write_text("axes:\n  scenario.altitud_m: [200]\n")
    db = tmp_path / "x.sqlite"
    assert cli.main(["experiment", str(bad), "--db", str(db)]) == 2
    assert "axes.scenario.altitud_m: unknown configuration key" in _one_line(
        capsys.readouterr().err)
    empty = tmp_path / "empty.yaml"
    empty.write_text("axes:\n  planner.lambda2: []\n")
    assert cli.main(["experiment", str(empty), "--db", str(db)]) == 2
    assert "empty list" in _one_line(capsys.readouterr().err)

    foreign = tmp_path / "foreign.sqlite"
    conn = sqlite3.connect(foreign)
    conn.execute("CREATE TABLE t (x)")
    conn.commit()
    conn.close()
    before = foreign.read_bytes()
    assert cli.main(["experiment", str(SMOKE), "--db", str(foreign)]) == 2
    assert "not an experiment database" in _one_line(capsys.readouterr().err)
    assert foreign.read_bytes() == before

    pytest.importorskip("distributed")
    monkeypatch.setattr(runner, "SCHEDULER_TIMEOUT_S", 1.0)
    assert cli.main(["experiment", str(SMOKE), "--db", str(db), "--scheduler",
                     "tcp://127.0.0.1:9"]) == 2
    assert "--scheduler tcp://127.0.0.1:9: no answer" in _one_line(capsys.readouterr().err)
    assert not db.exists()

    assert cli.main(["report", str(foreign), str(tmp_path / "r")]) == 2
    assert "not an experiment database" in _one_line(capsys.readouterr().err)
    assert cli.main(["report", str(tmp_path / "none.sqlite"), str(tmp_path / "r")]) == 2
    assert "no such database" in _one_line(capsys.readouterr().err)


@pytest.mark.scenario
def test_guidance_command_line(tmp_path, capsys):
    """``guidance experiment`` and ``guidance report`` through the package's entry point."""
    from guidance.cli import main as guidance_main

    db = tmp_path / "g.sqlite"
    assert guidance_main(["experiment", str(SMOKE), "--runs", "1", "--workers", "1", "--db",
                          str(db), "--json"]) == 0
    doc = _spec_json(capsys.readouterr().out)
    assert doc["runs_done"] == doc["runs_total"] == 5
    assert guidance_main(["report", str(db), str(tmp_path / "rep")]) == 0
    assert (tmp_path / "rep" / "README.md").exists()
    capsys.readouterr()
    assert guidance_main(["experiment", str(SMOKE), "--runs", "0"]) == 2
    assert "--runs" in _one_line(capsys.readouterr().err)
