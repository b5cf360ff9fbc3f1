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


@pytest.mark.parametrize("kind", LOADERS)
def test_a_file_that_is_not_utf8_is_one_line_naming_file_and_line(tmp_path, kind):
    load, error = LOADERS[kind]
    path = tmp_path / f"{kind}.yaml"
    path.write_bytes(LATIN1)
    with pytest.raises(error) as exc:
        load(path)
    assert str(exc.value) == f"{path}: not UTF-8 text (byte 0xe9 on line 3)"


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
    load, error = LOADERS[kind]
    text, line, key, first = DUPLICATES[kind]
    path = tmp_path / f"{kind}.yaml"
    path.write_text(text)
    with pytest.raises(error) as exc:
        load(path)
    assert str(exc.value) == f"{path}: line {line}: key {key!r} given twice (first on line {first})"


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


def test_runs_in_a_sweep_file_are_bounded(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("runs: 1000000000000\nextra: [{}]\n")
    with pytest.raises(ExperimentError) as exc:
        load_sweep(path)
    assert str(exc.value) == (f"{path}: runs: must be an integer >= 1 and <= 1000000, got "
                              f"1000000000000")
