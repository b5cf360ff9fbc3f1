"""The ``guidance`` command line, the default configuration file and the planner bench."""

from __future__ import annotations

import importlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from guidance import bench
from guidance.argtypes import configuration
from guidance.cli import build_parser, main
from guidance.config import config_from_dict, load_config

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_YAML = ROOT / "configs" / "default.yaml"
MISSION_KEYS = {"seed", "energy_wh", "error_m_mean", "error_m_per_target", "observed_pct",
                "all_observed", "lost_at_end", "plans", "plan_ms_median", "plan_ms_max"}


def _last_json(out: str) -> dict:
    return json.loads(out.strip().splitlines()[-1])


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# --------------------------------------------------------------------------- mission

@pytest.mark.scenario
def test_mission_json_last_line(capsys):
    rc = main(["mission", "--set", "scenario.duration_s=40", "--seed", "3", "--json"])
    out = capsys.readouterr().out
    assert rc == 0
    res = _last_json(out)
    assert MISSION_KEYS <= set(res)
    assert res["seed"] == 3 and res["duration_s"] == 40.0
    assert res["plans"] == 10                                  # one plan every 4 s
    assert len(res["observed_pct"]) == 1 and math.isfinite(res["energy_wh"])


@pytest.mark.scenario
def test_mission_plot_writes_a_png_of_the_same_run(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    png = tmp_path / "map.png"
    args = ["mission", "--set", "scenario.duration_s=40", "--seed", "3", "--json"]
    assert main(args) == 0
    plain = _last_json(capsys.readouterr().out)
    assert main([*args, "--plot", str(png)]) == 0
    plotted = _last_json(capsys.readouterr().out)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    # recording the history for the map does not change the run
    for key in ("energy_wh", "error_m_mean", "observed_pct", "plans"):
        assert plotted[key] == plain[key]


@pytest.mark.unit
def test_mission_plot_into_a_missing_directory_is_refused_before_flying(tmp_path, capsys):
    target = tmp_path / "no" / "map.png"
    rc = main(["mission", "--plot", str(target)])
    out, err = capsys.readouterr()
    assert rc == 2 and "does not exist" in _one_line(err)
    assert out == "" and not target.parent.exists()


@pytest.mark.unit
@pytest.mark.parametrize("args, named", [
    (["--set", "scenario.nope=1"], "scenario.nope"),
    (["--set", "nope.x=1"], "nope"),
    (["--set", "scenario.altitude_m=-5"], "scenario.altitude_m"),
    (["--set", "uav.max_bank_deg=abc"], "uav.max_bank_deg"),     # not a number
    (["--set", "mode=fast"], "mode"),
    (["--set", "no_equals_sign"], "KEY=VALUE"),
    (["--seed", "-1"], "--seed"),
])
def test_mission_bad_input_one_line_exit_2(capsys, args, named):
    """In process; ``python -m guidance`` as a process (exit code 2, one line, no traceback)
    is tests/test_sitl_mission.py's."""
    rc = main(["mission", *args])
    line = _one_line(capsys.readouterr().err)
    assert rc == 2
    assert named in line


@pytest.mark.unit
def test_unknown_key_lists_allowed(capsys):
    assert main(["mission", "--set", "scenario.nope=1"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "allowed" in line and "altitude_m" in line


@pytest.mark.unit
def test_bad_config_file_names_the_key(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text("scenario:\n  altitude_m: 500\n  bogus_key: 3\n")
    assert main(["mission", "--config", str(path)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "scenario.bogus_key" in line and "allowed" in line and str(path) in line


@pytest.mark.unit
def test_every_command_takes_config_and_the_old_scenario_flag_still_works():
    from guidance import daemon_cli, sitl
    from sim_vehicle import camera_node
    from sim_vehicle import cli as sim_cli

    mission = build_parser().parse_args(["mission", "--config", "a.yaml"])
    assert mission.config == "a.yaml"
    assert daemon_cli.build_parser().parse_args(["--mavlink", "u", "--config", "a.yaml"]) \
        .config == "a.yaml"
    for parser, required in [(sitl.build_parser(), []),          # guidance sitl's own options
                             (sim_cli.build_parser(), ["--mavlink", "u"]),
                             (camera_node.build_parser(), ["--pose", "u", "--to", "v"])]:
        for flag in ("--config", "--scenario"):
            assert parser.parse_args([*required, flag, "a.yaml"]).config == "a.yaml", flag


@pytest.mark.unit
@pytest.mark.parametrize("command", ["mission", "sitl --config", "sitl --scenario", "daemon",
                                     "sim-vehicle", "camera-node"])
def test_a_bad_config_file_is_one_line_with_its_path_once(tmp_path, monkeypatch, capsys,
                                                          command):
    from guidance import daemon_cli
    from sim_vehicle import camera_node
    from sim_vehicle import cli as sim_cli

    monkeypatch.setenv("MAVLINK20", "1")               # the MAVLink mains set it; keep it here
    bad = tmp_path / "bad.yaml"
    bad.write_text("uav:\n  max_accel_m_s2: 0\n")
    run = {"mission": lambda: main(["mission", "--config", str(bad)]),
           "sitl --config": lambda: main(["sitl", "--config", str(bad), "--report",
                                          str(tmp_path / "r")]),
           "sitl --scenario": lambda: main(["sitl", "--scenario", str(bad), "--report",
                                            str(tmp_path / "r")]),
           "daemon": lambda: daemon_cli.main(["--mavlink", "udp:127.0.0.1:9", "--config",
                                              str(bad)]),
           "sim-vehicle": lambda: sim_cli.main(["--mavlink", "udpout:127.0.0.1:9", "--config",
                                                str(bad)]),
           "camera-node": lambda: camera_node.main(["--pose", "udpin:127.0.0.1:9", "--to",
                                                    "udpout:127.0.0.1:9", "--config", str(bad)])}
    assert run[command]() == 2
    line = _one_line(capsys.readouterr().err)
    assert line.endswith(f"{bad}: uav.max_accel_m_s2: must be > 0.0, got 0.0")
    assert line.count(str(bad)) == 1
    assert not (tmp_path / "r").exists()                # refused before anything started


@pytest.mark.unit
def test_daemon_form_and_sitl_refuse_bad_options(capsys):
    assert main(["--mavlink", "udp:127.0.0.1:9", "--autopilot", "bogus"]) == 2
    assert "--autopilot" in _one_line(capsys.readouterr().err)
    assert main(["sitl", "--speedup", "-1"]) == 2
    assert "--speedup" in _one_line(capsys.readouterr().err)
    assert main(["sitl", "--vehicle", "arduplane"]) == 2
    assert "needs --ardupilot PATH" in _one_line(capsys.readouterr().err)
    assert main(["sitl", "--vehicle", "bogus"]) == 2
    assert "--vehicle" in _one_line(capsys.readouterr().err)
    assert main(["sitl", "--instance", "10"]) == 2
    assert "0..9" in _one_line(capsys.readouterr().err)


@pytest.mark.unit
def test_sitl_with_a_missing_autopilot_build_says_where_to_get_one(tmp_path, capsys):
    assert main(["sitl", "--vehicle", "arduplane", "--ardupilot", str(tmp_path / "arduplane"),
                 "--report", str(tmp_path / "r")]) == 2
    assert "waf" in _one_line(capsys.readouterr().err)
    assert main(["sitl", "--vehicle", "px4", "--px4", str(tmp_path),
                 "--report", str(tmp_path / "r")]) == 2
    assert "px4_sitl_default" in _one_line(capsys.readouterr().err)
    assert not (tmp_path / "r").exists()                   # nothing made before the check


# --------------------------------------------------------------------------- configs

@pytest.mark.unit
def test_default_yaml_equals_defaults():
    assert load_config(DEFAULT_YAML) == config_from_dict({})


@pytest.mark.unit
def test_default_yaml_lists_every_key():
    import yaml

    def leaves(d, prefix=""):
        out = set()
        for k, v in d.items():
            out |= leaves(v, f"{prefix}{k}.") if isinstance(v, dict) else {prefix + k}
        return out

    written = leaves(yaml.safe_load(DEFAULT_YAML.read_text()))
    assert written == leaves(config_from_dict({}).to_dict())


# --------------------------------------------------------------------------- bench

@pytest.fixture(scope="module")
def corpus():
    return bench.load_corpus()


@pytest.mark.unit
def test_corpus_shape(corpus):
    meta = bench.corpus_meta()
    assert len(corpus) >= 200 and meta["n_states"] == len(corpus)
    two = sum(st.n_targets == 2 for st in corpus)
    assert 0.4 <= two / len(corpus) <= 0.6
    assert any(st.in_view for st in corpus) and any(not st.in_view for st in corpus)
    assert {st.mode for st in corpus} == {"robust", "paper", "lookahead"}
    assert {st.altitude_m for st in corpus} == {200.0, 500.0, 1000.0}
    assert meta["reference"]["popsize"] == 40 and meta["reference"]["maxiter"] == 400


@pytest.mark.unit
def test_stored_reference_reevaluates_to_stored_cost(corpus):
    for st in corpus[::36]:
        model = bench.cost_model(st.cfg)
        now = float(model.problem(st.belief).cost(st.ref_controls[None])[0])
        assert now == pytest.approx(st.ref_cost, rel=bench.REL_TOL_REF)


@pytest.mark.scenario
def test_bench_subset_has_spec_keys(corpus):
    subset = corpus[::36]                       # six states, one and two targets
    assert {st.n_targets for st in subset} == {1, 2}
    res = bench.run_bench(subset, repeats=1, baseline_repeats=1, log=None)
    for key in bench.SPEC_KEYS:
        assert key in res and math.isfinite(res[key]), key
    assert res["n_states"] == len(subset)
    assert res["ref_stale_states"] == 0
    assert res["nondeterministic_states"] == 0
    assert res["cost_ratio_median"] > 0 and res["candidates_per_s"] > 0


@pytest.mark.scenario
def test_bench_cli_json_on_a_small_corpus(tmp_path, capsys):
    doc = json.loads(bench.CORPUS_PATH.read_text())
    doc["states"] = doc["states"][::54]
    doc["meta"]["n_states"] = len(doc["states"])
    path = tmp_path / "corpus.json"
    bench.save_corpus(doc, path)
    rc = main(["bench", "planner", "--json", "--corpus", str(path), "--repeats", "1"])
    captured = capsys.readouterr()
    assert rc == 0
    res = _last_json(captured.out)
    assert set(bench.SPEC_KEYS) <= set(res)
    assert res["n_states"] == len(doc["states"])
    assert np.isfinite([res[k] for k in bench.SPEC_KEYS]).all()
    assert "plan time, ms" in captured.out             # the table came before the JSON


@pytest.mark.scenario
def test_extending_the_corpus_runs_only_what_it_lacks():
    """A stored corpus is kept state for state; a configuration it lacks is run and
    searched (a tiny reference budget here), and its states come back in the grid's order."""
    doc = bench.read_corpus()
    label = "lookahead-n1-alt500-l1:400"
    lacking = {"meta": doc["meta"],
               "states": [st for st in doc["states"] if st["config_label"] != label]}
    out = bench.build_corpus(processes=1, log=None, keep=lacking, popsize=2, maxiter=2,
                             seeds=(0,))
    assert [st["id"] for st in out["states"]] == [st["id"] for st in doc["states"]]
    kept = {st["id"]: st for st in lacking["states"]}
    for st in out["states"]:
        if st["config_label"] == label:
            assert st["reference"]["costs_by_seed"] == [st["reference"]["cost"]]  # one seed
            assert st["track_means"] == next(d for d in doc["states"]
                                             if d["id"] == st["id"])["track_means"]
        else:
            assert st == kept[st["id"]]                    # kept as stored


@pytest.mark.unit
def test_bench_missing_corpus_is_one_line(tmp_path, capsys):
    rc = main(["bench", "planner", "--corpus", str(tmp_path / "none.json")])
    assert rc == 2
    assert "rebuild-corpus" in _one_line(capsys.readouterr().err)


# --------------------------------------------------------------------------- the MAVLink programs

@pytest.mark.unit
@pytest.mark.parametrize("program, config_flag, section, key, default, flag, value", [
    ("guidance.daemon_cli", "--config", "daemon", "plan_deadline_s", 0.5, "--plan-deadline",
     1.5),
    ("sim_vehicle.cli", "--scenario", "sim", "loiter_bank_deg", 20.0, "--loiter-bank-deg", 25.0),
])
def test_a_program_flag_sets_its_config_key_over_the_file(tmp_path, program, config_flag,
                                                          section, key, default, flag, value):
    """The defaults, then the file's value, then the flag's over the file's (the sim's file
    by its older flag name, --scenario)."""
    mod = importlib.import_module(program)
    path = tmp_path / "c.yaml"
    path.write_text(f"{section}:\n  {key}: 0.8\n")
    parse = mod.build_parser().parse_args

    def got(*argv):
        return getattr(getattr(configuration(parse(["--mavlink", "udp:127.0.0.1:14550", *argv]),
                                             mod.FLAG_KEYS), section), key)

    assert got() == default
    assert got(config_flag, str(path)) == 0.8
    assert got(config_flag, str(path), flag, str(value)) == value
