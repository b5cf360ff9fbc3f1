"""Hostile input (issue 10, cases 4, 5 and 7's YAML): every one a one-line error with exit code 2
before any work starts, or bounded; a sweep stops on Ctrl-C as the two-Ctrl-C rule says.

Each input here gave a traceback, a run that never ended, memory without bound or a record lost
after the mission on the code before; the tests run in-process (parsers, loaders, the sweep
driver with a duck-typed executor) but for one that needs real worker processes to show they
are stopped.
"""

from __future__ import annotations

import pytest

from guidance.argtypes import EXIT_BAD_INPUT
from guidance.config import ConfigError, load_config, read_yaml
from guidance.cue import CueError, Prior
from guidance.experiment.sweep import ExperimentError, load_sweep

pytestmark = pytest.mark.unit

LATIN1 = "scenario:\n  altitude_m: 200\n# caf\xe9\n".encode("latin-1")     # byte 0xe9, line 3
CUE = ("t_s: 0.0\ntargets:\n  - mean: [0, 0, 0, 0]\n"
       "    cov: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]\n")


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# ---- YAML: UTF-8 only, no key given twice, in every file the project loads ------------------

LOADERS = {
    "config": (load_config, ConfigError),
    "sweep": (load_sweep, ExperimentError),
    "cue": (Prior.from_file, CueError),
}


def _refused(tmp_path, kind: str, content: bytes) -> tuple[type, str, str]:
    """(the loader's error type, the path, the message) of loading ``content`` as ``kind``."""
    load, error = LOADERS[kind]
    path = tmp_path / f"{kind}.yaml"
    path.write_bytes(content)
    with pytest.raises(error) as exc:
        load(path)
    return error, str(path), str(exc.value)


@pytest.mark.parametrize("kind", LOADERS)
def test_a_file_that_is_not_utf8_is_one_line_naming_file_and_line(tmp_path, kind):
    error, path, message = _refused(tmp_path, kind, LATIN1)
    assert message == f"{path}: not UTF-8 text (byte 0xe9 on line 3)"
    print(f"issue 10 case 5: a non-UTF-8 {kind} file -> {error.__name__}: {message}")


DUPLICATES = {      # kind: (text, the second key's line, the key, the first one's line)
    "config": ("scenario:\n  altitude_m: 200\nmode: paper\nscenario:\n  n_targets: 2\n",
               4, "scenario", 1),
    "sweep": ("base:\n  mode: paper\naxes:\n  planner.lambda2: [0, 1]\n"
              "  planner.lambda2: [5]\n", 5, "planner.lambda2", 4),
    "cue": (CUE + "t_s: 3.0\n", 5, "t_s", 1),
}


@pytest.mark.parametrize("kind", LOADERS)
def test_a_key_given_twice_is_refused_with_its_line(tmp_path, kind):
    """PyYAML keeps the last of two equal keys: a second ``scenario:`` block replaced the first
    (altitude 200 m flown at the default 500 m) without a word."""
    text, line, key, first = DUPLICATES[kind]
    error, path, message = _refused(tmp_path, kind, text.encode())
    assert message == f"{path}: line {line}: key {key!r} given twice (first on line {first})"
    print(f"issue 10 case 7: a {kind} file with {key!r} twice -> {error.__name__}: {message}")


def test_nested_duplicates_and_merge_keys(tmp_path):
    path = tmp_path / "nested.yaml"
    path.write_text("scenario:\n  altitude_m: 200\n  n_targets: 1\n  altitude_m: 300\n")
    with pytest.raises(ConfigError, match=r"line 4: key 'altitude_m' given twice \(first on "
                                          r"line 2\)$"):
        read_yaml(path)
    # a merge key's keys may be overridden: that is what ``<<`` is for, not a repeat
    path.write_text("a: &base {x: 1, y: 2}\nb:\n  <<: *base\n  y: 3\n")
    assert read_yaml(path) == {"a": {"x": 1, "y": 2}, "b": {"x": 1, "y": 3}}
    path.write_text("- {x: 1}\n- {x: 1}\n")                  # equal mappings in a list: fine
    assert read_yaml(path) == [{"x": 1}, {"x": 1}]


def test_yaml_commands_refuse_bad_files_with_one_line_and_exit_2(tmp_path, capsys):
    from guidance import daemon_cli
    from guidance.cli import main

    bad = tmp_path / "latin1.yaml"
    bad.write_bytes(LATIN1)
    assert main(["mission", "--config", str(bad)]) == EXIT_BAD_INPUT
    assert _one_line(capsys.readouterr().err) == \
        f"guidance mission: {bad}: not UTF-8 text (byte 0xe9 on line 3)"
    assert main(["experiment", str(bad), "--db", str(tmp_path / "x.sqlite")]) == EXIT_BAD_INPUT
    assert "not UTF-8 text" in _one_line(capsys.readouterr().err)
    assert not (tmp_path / "x.sqlite").exists()
    # the daemon reads its cue before it opens a link or warms the planner up
    assert daemon_cli.main(["--mavlink", "udpin:127.0.0.1:9", "--cue", str(bad),
                            "--quiet"]) == EXIT_BAD_INPUT
    assert _one_line(capsys.readouterr().err) == \
        f"guidance: {bad}: not UTF-8 text (byte 0xe9 on line 3)"
    print(f"issue 10 case 5: a non-UTF-8 file to guidance mission --config, guidance "
          f"experiment, the daemon's --cue: exit {EXIT_BAD_INPUT} and one line each, no database")


# ---- command lines: bounded numbers, connection strings, output paths before the work -------

def _parsers():
    from guidance import cli, daemon_cli
    from guidance.experiment import cli as experiment_cli
    from sim_vehicle import camera_node
    from sim_vehicle import cli as sim_cli

    return {"guidance": cli.build_parser, "daemon": daemon_cli.build_parser,
            "sim-vehicle": sim_cli.build_parser, "camera-node": camera_node.build_parser,
            "python -m guidance.experiment": experiment_cli.build_parser}


DAEMON = ["--mavlink", "udpin:127.0.0.1:14550"]
SIM = ["--mavlink", "udpout:127.0.0.1:14550"]
CAMERA = ["--pose", "udpin:127.0.0.1:14030", "--to", "udpout:127.0.0.1:14600"]
SWEEP = ["experiment", "sweep.yaml"]

# (program, arguments with {missing}: a directory that is not there, {file}: a plain file,
# {dir}: a directory; the one-line error's tail)
BAD_ARGS = [
    ("guidance", [*SWEEP, "--runs", "1000000000000"],
     "argument --runs: must be an integer 1..1000000, got 1000000000000"),
    ("python -m guidance.experiment", [*SWEEP, "--runs", "1000000000000"],
     "argument --runs: must be an integer 1..1000000, got 1000000000000"),
    ("guidance", [*SWEEP, "--workers", "100000"], "argument --workers: must be an integer "
                                                  "1..1024, got 100000"),
    ("guidance", ["bench", "planner", "--repeats", "1e9"], "argument --repeats: must be an "
                                                           "integer 1..1000, got '1e9'"),
    ("guidance", ["sitl", "--duration", "1e9"], "argument --duration: must be a number of "
                                                "seconds > 0 to 86400 (a day of vehicle time)"),
    ("guidance", ["sitl", "--speedup", "1e9"], "argument --speedup: must be a number > 0 and "
                                               "<= 1000, got 1e9"),
    ("sim-vehicle", [*SIM, "--duration", "1e9"], "argument --duration: must be a number of "
                                                 "seconds 0 to 86400"),
    ("sim-vehicle", [*SIM, "--start-timeout", "1e12"], "argument --start-timeout: must be a "
                                                       "number of seconds > 0 to 86400 (a day)"),
    ("camera-node", [*CAMERA, "--duration", "1e9"], "argument --duration: must be a number of "
                                                    "seconds > 0 to 86400"),
    ("daemon", [*DAEMON, "--cue", "c.yaml", "--wait-cue", "1e9"], "argument --wait-cue: must "
                                                                  "be a number of seconds > 0"),
    # connection strings: pymavlink raised at the first datagram (port > 65535) or exited
    # without a word on stderr (no port)
    ("daemon", ["--mavlink", ""], "argument --mavlink: must be a MAVLink connection string "
                                  "(e.g. udpin:127.0.0.1:14550), got ''"),
    ("daemon", ["--mavlink", "udpout:127.0.0.1:70000"], "argument --mavlink: must be "
     "udpout:HOST:PORT with a port 1..65535, got 'udpout:127.0.0.1:70000'"),
    ("daemon", [*DAEMON, "--camera", "udpin:127.0.0.1"], "argument --camera: must be "
                                                         "udpin:HOST:PORT"),
    ("sim-vehicle", ["--mavlink", "udpout:127.0.0.1:70000"], "argument --mavlink: must be "
                                                             "udpout:HOST:PORT with a port"),
    ("sim-vehicle", [*SIM, "--out", "udpout:127.0.0.1:65536"], "argument --out: must be "
                                                               "udpout:HOST:PORT"),
    ("sim-vehicle", ["--mavlink", "tcp:a:b:5760"], "argument --mavlink: must be tcp:HOST:PORT"),
    ("camera-node", ["--pose", "udpin:127.0.0.1:0", "--to", "udpout:127.0.0.1:1"],
     "argument --pose: must be udpin:HOST:PORT with a port 1..65535"),
    ("guidance", ["sitl", "--out", "udpout:127.0.0.1:99999"], "argument --out: must be"),
    # outputs: found today only when written, after the mission (the record lost)
    ("daemon", [*DAEMON, "--record", "{missing}/d.json"],
     "argument --record: cannot write {missing}/d.json: directory '{missing}' does not exist"),
    ("daemon", [*DAEMON, "--tlog", "{missing}/d.tlog"], "argument --tlog: cannot write"),
    ("daemon", [*DAEMON, "--record", "{dir}"], "argument --record: must be a file to write, "
                                               "got '{dir}' (a directory)"),
    ("sim-vehicle", [*SIM, "--record", "{missing}/s.json"], "argument --record: cannot write"),
    ("sim-vehicle", [*SIM, "--cue-out", "{file}/cue.yaml"],
     "argument --cue-out: cannot write {file}/cue.yaml: '{file}' is not a directory"),
    ("camera-node", [*CAMERA, "--record", "{missing}/c.json"], "argument --record: cannot"),
    ("camera-node", [*CAMERA, "--cue-out", "{missing}/c.yaml"], "argument --cue-out: cannot"),
    ("guidance", [*SWEEP, "--report", "{file}/rep"],
     "argument --report: cannot write into {file}/rep: '{file}' is not a directory"),
    ("guidance", [*SWEEP, "--db", "{missing}/x.sqlite"], "argument --db: cannot write"),
    ("guidance", ["report", "db.sqlite", "{file}/rep"], "argument DIR: cannot write into"),
    ("guidance", ["sitl", "--report", "{file}/rep"], "argument --report: cannot write into"),
    ("guidance", ["bench", "autopilots", "--out", "{file}/t"], "argument --out: cannot write"),
    ("python -m guidance.experiment", [*SWEEP, "--report", "{file}/r"], "argument --report: "),
]


def _paths(tmp_path) -> dict:
    (tmp_path / "afile").write_text("")
    return {"missing": str(tmp_path / "nodir"), "file": str(tmp_path / "afile"),
            "dir": str(tmp_path)}


@pytest.mark.parametrize("prog,argv,tail", BAD_ARGS, ids=lambda v: v if isinstance(v, str)
                         and len(v) < 30 else None)
def test_bad_command_line_is_one_line_before_any_work(tmp_path, prog, argv, tail):
    from guidance.argtypes import UsageError

    paths = _paths(tmp_path)
    argv = [a.format(**paths) for a in argv]
    with pytest.raises(UsageError) as exc:
        _parsers()[prog]().parse_args(argv)
    msg = str(exc.value)
    assert "\n" not in msg and tail.format(**paths) in msg, msg
    print(f"issue 10 case {4 if 'number' in msg or 'integer' in msg else 5}: {prog} "
          f"{' '.join(argv)} -> one-line usage error at parse time: {msg}")


@pytest.mark.parametrize("prog,argv", [
    ("daemon", ["--mavlink", "udpin::14550", "--record", "{dir}/d.json", "--tlog",
                "{dir}/d.tlog"]),
    ("daemon", ["--mavlink", "/dev/ttyACM0,57600", "--camera", "tcp:localhost:5763"]),
    ("sim-vehicle", [*SIM, "--out", "udpbcast:10.0.0.255:14550", "--duration", "0",
                     "--speedup", "1000", "--record", "{dir}/s.json"]),
    ("guidance", [*SWEEP, "--runs", "1000000", "--report", "{missing}/new/rep",
                  "--db", "{dir}/x.sqlite"]),
    ("guidance", ["sitl", "--duration", "86400", "--report", "{missing}/r"]),
])
def test_good_command_lines_still_parse(tmp_path, prog, argv):
    paths = _paths(tmp_path)
    _parsers()[prog]().parse_args([a.format(**paths) for a in argv])
    assert not (tmp_path / "nodir").exists()          # a report directory is made later


def test_bad_urls_exit_2_with_one_line(capsys):
    """The programs' mains, not only their parsers: before, ``--mavlink ''`` was a ValueError
    traceback after the planner's warm-up, and a port over 65535 an OverflowError at the sim's
    first datagram."""
    from guidance import daemon_cli
    from sim_vehicle import cli as sim_cli

    assert sim_cli.main(["--mavlink", "udpout:127.0.0.1:70000", "--start", "now",
                         "--duration", "1", "--quiet"]) == EXIT_BAD_INPUT
    assert "with a port 1..65535" in _one_line(capsys.readouterr().err)
    assert daemon_cli.main(["--mavlink", "", "--quiet"]) == EXIT_BAD_INPUT
    assert "must be a MAVLink connection string" in _one_line(capsys.readouterr().err)
    print(f"issue 10 case 5: sim-vehicle --mavlink udpout:127.0.0.1:70000 and the daemon's "
          f"--mavlink '': exit {EXIT_BAD_INPUT}, one line each, no traceback")


def test_runs_in_a_sweep_file_are_bounded(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("runs: 1000000000000\nextra: [{}]\n")
    with pytest.raises(ExperimentError) as exc:
        load_sweep(path)
    assert str(exc.value) == (f"{path}: runs: must be an integer >= 1 and <= 1000000, got "
                              f"1000000000000")
    print(f"issue 10 case 4: runs: 1000000000000 in a sweep file -> {exc.value}")


# ---- sweeps: bounded work lists and the two-Ctrl-C rule -------------------------------------

def _sweep():
    from guidance.experiment.sweep import sweep_from_dict

    return sweep_from_dict({"runs": 3, "base": {"mode": "paper"},
                            "axes": {"scenario.altitude_m": [200, 500]}}, "s.yaml")


def _row(config_dict, seed) -> dict:
    """A run's row without flying it (the driver only stores what comes back)."""
    return {"seed": seed, "energy_wh": 1.0, "error_m_mean": 2.0, "error_m_per_target": [2.0],
            "observed_pct": [50.0], "observed_pct_mean": 50.0, "all_observed": 1,
            "lost_at_end": 0, "plans": 1, "plan_ms_mean": 1.0, "plan_ms_median": 1.0,
            "plan_ms_max": 1.0, "cpu_s": 0.0, "wall_s": 0.0, "host": "test"}


def _store(path):
    from guidance.experiment.store import Store

    store = Store.open(path)
    store.add_sweep(_sweep(), "test", "test")
    return store


def test_the_missing_runs_of_a_million_run_sweep_are_not_listed_at_once(tmp_path):
    """--runs 1000000000000 grew memory at 170-280 MB/s: every missing (configuration, seed)
    was listed before the first run. At the bound (a million) they are made as they are taken."""
    import itertools
    import tracemalloc

    from guidance.argtypes import MAX_RUNS
    from guidance.experiment.runner import missing_runs

    sweep = _sweep()
    with _store(tmp_path / "m.sqlite") as store:
        store.insert_run(dict(_row(None, 1), config_hash=sweep.configs[0].hash,
                              finished_unix=0.0))
        tracemalloc.start()
        try:
            n, pairs = missing_runs(sweep, store, MAX_RUNS)
            first = list(itertools.islice(pairs, 4))
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
    assert n == 2 * MAX_RUNS - 1
    assert first == [(0, 0), (1, 0), (1, 1), (0, 2)]            # seed-major, seed 1 of 0 done
    assert peak < 1_000_000                                      # a list of them is ~190 MB
    print(f"issue 10 case 4: {n:,} missing runs (--runs at its bound, {MAX_RUNS:,}): peak "
          f"traced memory {peak / 1e3:.1f} kB taking the first 4 (a list: ~190 MB)")


def test_stop_request_counts_sigint_and_puts_the_handler_back():
    import signal

    from guidance.experiment.stop import StopRequest

    before = signal.getsignal(signal.SIGINT)
    stop = StopRequest()
    with stop.on_sigint():
        signal.raise_signal(signal.SIGINT)
        assert stop.finishing and not stop.now
        signal.raise_signal(signal.SIGINT)
        assert stop.now
    assert signal.getsignal(signal.SIGINT) is before


class _HeldExecutor:
    """A duck-typed executor whose runs finish one per wait, oldest first. ``press_at``: the
    n-th run whose outcome is taken gets a real SIGINT to this process meanwhile, as a Ctrl-C
    may land at any instant of the driver's loop."""

    workers, description, kind = 1, "held", "held"

    def __init__(self, press_at: int | None = None):
        self.pending, self.seeds, self.outcomes = [], [], 0
        self.press_at, self.pressed, self.submits_after_press = press_at, False, 0

    def submit(self, fn, *args):
        import concurrent.futures as cf

        fut = cf.Future()
        self.pending.append((fut, fn, args))
        self.seeds.append(args[1])
        self.submits_after_press += self.pressed
        return fut

    def wait_any(self, fs, timeout_s=None):
        fut, fn, args = self.pending.pop(0)
        fut.set_result(fn(*args))
        return {fut}, set(fs) - {fut}

    def outcome(self, fut):
        import signal

        from guidance.experiment.runner import LocalExecutor

        self.outcomes += 1
        if self.outcomes == self.press_at:
            self.pressed = True
            signal.raise_signal(signal.SIGINT)
        return LocalExecutor.outcome(fut)

    cancel = staticmethod(lambda fut: False)

    def close(self, cancel=False):
        self.closed_now = cancel


@pytest.mark.scenario
def test_first_ctrl_c_finishes_the_runs_in_flight_keeps_every_row_and_starts_none(tmp_path):
    """Before, the Ctrl-C was a KeyboardInterrupt wherever it landed: here, while a finished
    run was being taken, whose row was then lost."""
    from guidance.experiment.runner import run_sweep

    sweep = _sweep()
    with _store(tmp_path / "c.sqlite") as store:
        ex = _HeldExecutor(press_at=2)
        out = run_sweep(sweep, store, 3, ex, run_fn=_row)
        assert out.interrupted and ex.submits_after_press == 0 and not ex.closed_now
        # a window of 4, topped up to 5 before the press; the 5 finished, all kept; not the 6th
        assert len(ex.seeds) == ex.outcomes == 5
        assert out.runs_done == out.runs_total == 5
        again = run_sweep(sweep, store, 3, _HeldExecutor(), run_fn=_row)
        assert again.runs_done == 1 and again.runs_total == 6 and not again.interrupted
        print(f"issue 10 case 4: first Ctrl-C while a finished run is taken: runs kept "
              f"{out.runs_done} of {out.runs_total} finished, runs started after it "
              f"{ex.submits_after_press}; the resumed sweep ran the {again.runs_done} left")


def _slow_row(config_dict, seed):
    """Seed 0 at once; the others mark that they run (the worker's pid) and take 30 s."""
    import os
    import time
    from pathlib import Path

    if seed == 0:
        return _row(config_dict, seed)
    Path(os.environ["HOSTILE_RUNNING_DIR"], str(os.getpid())).write_text(str(seed))
    time.sleep(30.0)
    return _row(config_dict, seed)


@pytest.mark.scenario
def test_second_ctrl_c_stops_now_and_its_workers_with_them(tmp_path, monkeypatch):
    """Real worker processes, because they are the point: after two Ctrl-C the driver used to
    shut the pool down without its workers, and the exit then waited on their runs (an hour
    for a long one). Now the second Ctrl-C kills them and every finished row stays."""
    import os
    import signal
    import threading
    import time

    from guidance.experiment.runner import LocalExecutor, run_sweep

    running = tmp_path / "running"
    running.mkdir()
    monkeypatch.setenv("HOSTILE_RUNNING_DIR", str(running))
    pressed: dict = {}

    def ctrl_c_twice():
        give_up = time.monotonic() + 60
        while not any(running.iterdir()):
            if time.monotonic() > give_up:
                return                      # no run started: press nothing (the test fails)
            time.sleep(0.05)
        pressed["worker"] = int(next(running.iterdir()).name)
        os.kill(os.getpid(), signal.SIGINT)        # run_sweep is waiting on a 30 s run
        time.sleep(0.5)
        pressed["t"] = time.monotonic()
        os.kill(os.getpid(), signal.SIGINT)

    presser = threading.Thread(target=ctrl_c_twice, daemon=True)
    sweep = _sweep()
    with _store(tmp_path / "k.sqlite") as store:
        executor = LocalExecutor(1)
        presser.start()
        out = run_sweep(sweep, store, 3, executor, run_fn=_slow_row)
        stopped = time.monotonic()
        presser.join(timeout=5)
        assert "t" in pressed, "no run started in 60 s"
        assert out.interrupted and stopped - pressed["t"] < 10.0
        assert out.runs_total == out.runs_done == 2         # seed 0 of each configuration
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:
            try:
                os.kill(pressed["worker"], 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
        else:
            pytest.fail("the worker still runs after the second Ctrl-C")
        print(f"issue 10 case 4: second Ctrl-C during a 30 s run: sweep stopped "
              f"{stopped - pressed['t']:.2f} s after it, {out.runs_done} finished rows kept, "
              f"worker {pressed['worker']} gone")


def test_a_yaml_file_too_big_to_be_a_configuration_is_refused_unread(tmp_path, monkeypatch):
    from guidance import yaml_file

    monkeypatch.setattr(yaml_file, "MAX_YAML_BYTES", 64)
    path = tmp_path / "big.yaml"
    path.write_text("extra:\n" + "  - {}\n" * 20)
    with pytest.raises(ConfigError) as exc:
        read_yaml(path)
    size = path.stat().st_size
    assert str(exc.value) == f"{path}: {size} bytes; a YAML file here must be at most 64"
