"""Sweep files: expansion, identity, and one-line errors naming what is wrong."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from guidance.config import config_from_dict, with_overrides
from guidance.experiment.sweep import ExperimentError, config_hash, load_sweep, sweep_from_dict

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


@pytest.mark.unit
def test_paper_grid_is_the_papers_33_configurations():
    sw = load_sweep(CONFIGS / "paper.yaml")
    assert (len(sw.configs), sw.runs, sw.n_runs) == (33, 500, 16500)
    cells = {(c.cfg.scenario.n_targets, c.cfg.scenario.altitude_m, c.cfg.planner.lambda2)
             for c in sw.configs}
    one = {(1, a, l2) for a in (200.0, 500.0, 1000.0) for l2 in (0.0, 1.0, 5.0, 10.0, 15.0, 20.0)}
    two = {(2, a, l2) for a in (200.0, 500.0, 1000.0) for l2 in (0.0, 1.0, 5.0, 10.0, 15.0)}
    assert cells == one | two
    assert {c.cfg.mode for c in sw.configs} == {"paper"}
    assert {c.cfg.planner.lambda1 for c in sw.configs} == {1.0}
    assert {c.cfg.scenario.duration_s for c in sw.configs} == {400.0}


@pytest.mark.unit
def test_robust_grid_is_the_same_grid_in_robust_mode():
    paper, robust = load_sweep(CONFIGS / "paper.yaml"), load_sweep(CONFIGS / "robust.yaml")
    assert {c.cfg.mode for c in robust.configs} == {"robust"}
    assert [with_overrides(c.cfg, {"mode": "paper"}) for c in robust.configs] == \
        [c.cfg for c in paper.configs]
    assert not {c.hash for c in paper.configs} & {c.hash for c in robust.configs}


@pytest.mark.unit
def test_lookahead_default_is_cells_of_the_lookahead_and_two_target_sweeps():
    sw = load_sweep(CONFIGS / "lookahead_default.yaml")
    assert (len(sw.configs), sw.runs) == (42, 500)
    others = {c.hash for name in ("lookahead_vs_baselines", "two_targets", "baselines", "robust")
              for c in load_sweep(CONFIGS / f"{name}.yaml").configs}
    assert {c.hash for c in sw.configs} <= others          # one database serves them all
    la = [c.cfg for c in sw.configs if c.cfg.mode == "lookahead"]
    assert {(c.planner.lambda2, c.ring_components) for c in la} == {(400.0, 8)}
    clair = [c for c in la if c.planner.kind == "clairvoyant"]
    assert {c.scenario.n_targets for c in clair} == {2} and len(clair) == 3


@pytest.mark.unit
@pytest.mark.parametrize("name", ["baselines", "smoke", "one_altitude", "robust_beyond",
                                  "horizon"])
def test_shipped_sweeps_load(name):
    sw = load_sweep(CONFIGS / f"{name}.yaml")
    assert len({c.hash for c in sw.configs}) == len(sw.configs) > 0
    if name == "baselines":
        kinds = {c.cfg.planner.kind for c in sw.configs}
        assert kinds == {"slsqp", "lead_pursuit", "vector_field", "greedy_worst",
                         "straight_level"}
        assert len(sw.configs) == 30
    if name == "robust_beyond":            # the robust grid's scenarios past its ratios
        assert len(sw.configs) == 18 and sw.runs == 200
        assert {c.cfg.planner.lambda2 for c in sw.configs} == {40.0, 80.0, 160.0}
        robust = {(c.cfg.scenario.n_targets, c.cfg.scenario.altitude_m): c.cfg.to_dict()
                  for c in load_sweep(CONFIGS / "robust.yaml").configs}
        for c in sw.configs:               # only lambda2 differs: the same report family
            mine = c.cfg.to_dict()
            base = robust[(c.cfg.scenario.n_targets, c.cfg.scenario.altitude_m)]
            base["planner"]["lambda2"] = mine["planner"]["lambda2"]
            assert mine == base


@pytest.mark.unit
def test_identity_is_the_full_resolved_config():
    base = config_from_dict({})
    same = config_from_dict({"mode": "lookahead", "planner": {"lambda2": 400},  # the defaults
                             "scenario": {"altitude_m": 500}})
    assert config_hash(base) == config_hash(same)
    for key, value in [("scenario.duration_s", 399.0), ("tracker.gate_prob", 0.99),
                       ("origin.lat_deg", 10.0), ("planner.seed", 1),
                       ("sim.loiter_bank_deg", 25.0), ("daemon.plan_deadline_s", 1.0),
                       ("sim.vehicle_dt_s", 0.01)]:
        assert config_hash(with_overrides(base, {key: value})) != config_hash(base), key


@pytest.mark.unit
def test_added_keys_leave_stored_identities_alone():
    """Keys added to the Config since docs/results was made hash as before while at their
    defaults: every configuration of the stored results is still one of the sweep files'.
    robust at its default ratio is the default configuration of before lookahead became the
    default, identity and all."""
    assert config_hash(config_from_dict({"mode": "robust"})) == "9bc7e1f250cff6ce"
    summary = (ROOT / "docs" / "results" / "summary.json").read_text()
    stored = set(re.findall(r'"config_hash": "([0-9a-f]{16})"', summary))
    ours = {c.hash for path in sorted(CONFIGS.glob("*.yaml")) if path.name != "default.yaml"
            for c in load_sweep(path).configs}
    assert len(stored) == 126 and stored <= ours


@pytest.mark.unit
def test_order_and_extra():
    doc = {"runs": 2, "axes": {"scenario.altitude_m": [200, 1000]},
           "grids": [{"planner.lambda2": [0, 5]}],
           "extra": [{"planner.kind": "straight_level"}]}
    sw = sweep_from_dict(doc)
    got = [(c.cfg.scenario.altitude_m, c.cfg.planner.lambda2, c.cfg.planner.kind)
           for c in sw.configs]
    assert got == [(200.0, 0.0, "nbo"), (200.0, 5.0, "nbo"), (1000.0, 0.0, "nbo"),
                   (1000.0, 5.0, "nbo"), (500.0, 400.0, "straight_level")]  # lookahead's


BAD = [
    ({"axes": {"scenario.nope": [1]}}, "axes.scenario.nope: unknown configuration key"),
    ({"axes": {"nope.x": [1]}}, "axes.nope.x: unknown configuration key"),
    ({"axes": {"scenario": [1]}}, "axes.scenario: is a section"),
    ({"axes": {"planner.lambda2": []}}, "axes.planner.lambda2: empty list"),
    ({"axes": {}}, "axes: empty"),
    ({"runs": 3}, "empty grid"),
    ({"base": {"mode": "robust"}}, "empty grid"),
    ({"axes": {"planner.lambda2": [0, -1]}}, "planner.lambda2: must be >= 0"),
    ({"axes": {"mode": ["paper", "fast"]}}, "mode: must be one of paper, robust"),
    ({"axes": {"planner.kind": ["nbo", "magic"]}}, "planner.kind: must be one of"),
    ({"axes": {"planner.lambda2": [0, 0]}}, "axes.planner.lambda2: value 0 listed twice"),
    ({"axes": {"planner.lambda2": 5}}, "axes.planner.lambda2: must be a list"),
    ({"axes": {"planner.lambda2": [1]}, "grids": [{"planner.lambda2": [2]}]},
     "grids[0].planner.lambda2: also in axes"),
    ({"axes": {"planner.lambda2": [0]}, "extra": [{"planner.lambda2": 0}]},
     "extra[0] {planner.lambda2: 0}: the same configuration as axes"),
    ({"base": {"scenario": {"altitude": 5}}, "extra": [{}]}, "base.scenario.altitude: unknown"),
    ({"axes": {"planner.lambda2": [0]}, "runs": 0}, "runs: must be an integer >= 1"),
    ({"axis": {"planner.lambda2": [0]}}, "axis: unknown key"),
    ({"grids": []}, "grids: must be a non-empty list"),
]


@pytest.mark.unit
@pytest.mark.parametrize("doc, message", BAD)
def test_bad_sweeps_one_line_naming_the_key(doc, message):
    with pytest.raises(ExperimentError) as err:
        sweep_from_dict(doc, "sweep.yaml")
    text = str(err.value)
    assert "\n" not in text and text.startswith("sweep.yaml: ")
    assert message in text, text


@pytest.mark.unit
def test_unreadable_and_invalid_files(tmp_path):
    with pytest.raises(ExperimentError, match="cannot read"):
        load_sweep(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("axes: [unclosed\n")
    with pytest.raises(ExperimentError, match="not valid YAML"):
        load_sweep(bad)
    ok = tmp_path / "ok.yaml"
    ok.write_text(yaml.safe_dump({"extra": [{}]}))
    sw = load_sweep(ok)
    assert sw.name == "ok" and len(sw.configs) == 1


@pytest.mark.unit
def test_the_store_keeps_what_the_identity_hashes(tmp_path):
    """A configuration is stored as it is hashed, so one registered after a key was added
    reads like one registered before (a report groups them in one family)."""
    import json

    from guidance.config import identity_dict
    from guidance.experiment.store import Store

    sw = sweep_from_dict({"extra": [{}, {"sim.loiter_bank_deg": 25.0}]})
    with Store.open(tmp_path / "runs.db") as store:
        store.add_sweep(sw, "test", "local")
        stored = {h: json.loads(text) for h, text in
                  store.conn.execute("SELECT hash, config_json FROM configs")}
    default, steep = sw.configs
    assert stored[default.hash] == identity_dict(default.cfg)
    assert "daemon" not in stored[default.hash]
    assert set(stored[default.hash]["sim"]) == {"physics_dt_s"}
    assert stored[steep.hash]["sim"] == {"physics_dt_s": 2.0, "loiter_bank_deg": 25.0}
    for sc in sw.configs:
        assert config_from_dict(stored[sc.hash]) == sc.cfg
