"""guidance bench autopilots: the parts that fly nothing (jobs, rows kept across calls,
aggregation, the table) and its refusals; the flights themselves are the autopilot tests'."""

from __future__ import annotations

import json

import pytest

from guidance import autopilot_table as at
from guidance.cli import main
from guidance.config import with_overrides
from guidance.experiment.sweep import config_hash

pytestmark = pytest.mark.unit


def _row(case, vehicle, seed, err, obs, **kw):
    base = {"case": case, "vehicle": vehicle, "seed": seed, "error_m_mean": err,
            "observed_pct": obs, "energy_wh": 14.0, "energy_table_wh": 13.0,
            "roll_err_deg_median": 1.0, "roll_err_deg_p90": 30.0,
            "roll_err_deg_p90_settled": 2.0, "altitude_dev_m_max": 5.0,
            "airspeed_m_s_min": 17.0, "airspeed_m_s_max": 24.0, "roll_deg_max": 31.0,
            "deadline_misses": 1, "plans": 100, "crashed": False, "all_observed": True,
            "lost_at_end": False, "wall_s": 60.0, "speedup_achieved": 9.5,
            "sim": {"error_m_mean": 6.0, "observed_pct": [60.0], "energy_wh": 12.5,
                    "deadline_misses": 0, "plans": 100, "wall_s": 25.0},
            "mission": at.mission_hash(case, vehicle)}
    return {**base, **kw}


def test_jobs_go_case_by_case_seed_by_seed_over_every_autopilot():
    js = at.jobs(["500m-1", "200m-1"], ["arduplane", "px4"], [0, 1])
    assert [j.key for j in js[:4]] == [("500m-1", "arduplane", 0), ("500m-1", "px4", 0),
                                       ("500m-1", "arduplane", 1), ("500m-1", "px4", 1)]
    assert len(js) == 8 and js[4].case == "200m-1"


def test_missions_differ_only_where_the_case_and_the_airframe_say():
    one, low, two = (at.mission(c, "arduplane") for c in ("500m-1", "200m-1", "500m-2"))
    assert (one.scenario.altitude_m, one.scenario.n_targets) == (500.0, 1)
    assert (low.scenario.altitude_m, two.scenario.n_targets) == (200.0, 2)
    assert (one.mode, one.planner.lambda2, one.scenario.duration_s) == ("lookahead", 400.0, 400.0)
    assert at.mission("500m-1", "px4").scenario.target_speed_m_s == 5.0
    assert one.scenario.target_speed_m_s == 10.0


def test_rows_survive_a_torn_last_line_and_are_not_flown_again(tmp_path, monkeypatch):
    rows = tmp_path / "rows.jsonl"
    rows.write_text(json.dumps(_row("500m-1", "arduplane", 0, 10.0, [40.0])) + "\n{\"case\": ")
    flown = []

    def fake_run(job, paths, out, instance):
        flown.append(job.key)
        return _row(job.case, job.vehicle, job.seed, 20.0, [30.0])

    monkeypatch.setattr(at, "run_job", fake_run)
    got = at.measure(at.jobs(["500m-1"], ["arduplane"], [0, 1]), {}, tmp_path, 9,
                     lambda line: None)
    assert flown == [("500m-1", "arduplane", 1)]
    assert sorted(r["seed"] for r in got) == [0, 1]
    assert len(at.load_rows(rows)) == 2                       # the new row appended whole


@pytest.mark.parametrize("mission,says", [
    (None, "seed 0 does not name its mission (a table from before rows did); fly into a new "
           "--out directory"),
    ("0123456789abcdef", "seed 0 was flown with mission 0123456789abcdef, not this code's "),
])
def test_rows_of_another_mission_are_refused_before_anything_flies(mission, says, tmp_path,
                                                                   monkeypatch, capsys):
    row = _row("500m-1", "arduplane", 0, 10.0, [40.0], mission=mission)
    if mission is None:
        del row["mission"]
    (tmp_path / "rows.jsonl").write_text(json.dumps(row) + "\n")
    monkeypatch.setattr(at, "run_job", lambda *a: pytest.fail("flew"))
    assert at.run({}, tmp_path, ["500m-1"], ["arduplane"], [0, 1], 9, False) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and says in err
    assert not (tmp_path / "table.md").exists()
    robust = with_overrides(at.mission("500m-1", "arduplane"), {"mode": "robust"})
    assert config_hash(robust) != at.mission_hash("500m-1", "arduplane")


def test_aggregate_means_extremes_and_failures():
    rows = [_row("500m-1", "arduplane", 0, 10.0, [40.0], altitude_dev_m_max=3.0),
            _row("500m-1", "arduplane", 1, 30.0, [20.0], airspeed_m_s_min=16.2,
                 crashed=True),
            {"case": "500m-1", "vehicle": "arduplane", "seed": 2, "failed": "no handover"},
            _row("500m-2", "px4", 0, 4.0, [90.0, 70.0])]
    a, b = at.aggregate(rows)
    assert (a["case"], a["vehicle"], a["seeds"], a["failed"]) == ("500m-1", "arduplane",
                                                                  [0, 1], [2])
    assert a["error_m"] == pytest.approx(20.0) and a["observed_pct"] == pytest.approx(30.0)
    assert a["crashed"] == 1 and a["airspeed_m_s_min"] == 16.2
    assert a["altitude_dev_m_max"] == 5.0 and a["late_plans"] == 2 and a["plans"] == 200
    assert b["observed_pct"] == pytest.approx(80.0)           # two targets: their mean
    table = at.format_table([a, b])
    lines = table.splitlines()
    assert len(lines) == 4 and all(ln.count("|") == lines[0].count("|") for ln in lines)
    assert "| 500m-1 | arduplane | 2 | 1 | 1 | 20.0 (6.0) | 30 (60) |" in lines[2]


def test_a_row_without_an_envelope_figure_is_left_out_of_that_extreme():
    """A run whose trace had nothing after the handover (seen: the daemon died 340 s in)
    has altitude_dev_m_max None: the extreme is over the others', not a TypeError."""
    rows = [_row("500m-1", "px4", 0, 3.0, [80.0], altitude_dev_m_max=4.0),
            _row("500m-1", "px4", 1, 3.0, [80.0], altitude_dev_m_max=None)]
    (a,) = at.aggregate(rows)
    assert a["altitude_dev_m_max"] == 4.0 and a["seeds"] == [0, 1]


@pytest.mark.parametrize("argv,says", [
    (["--vehicles", "px4"], "px4 needs --px4 PATH"),
    (["--vehicles", "arduplane,foo"], "comma-separated list of arduplane, px4"),
    (["--cases", "300m-1"], "comma-separated list of 500m-1, 200m-1, 500m-2"),
    (["--seeds", "4-2"], "A <= B"),
    (["--px4", "nowhere", "--vehicles", "px4"], "not found at"),
])
def test_bad_arguments_are_one_line_refusals(argv, says, tmp_path, capsys):
    assert main(["bench", "autopilots", "--out", str(tmp_path / "t"), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert says in err and len(err.splitlines()) == 1
    assert not (tmp_path / "t" / "rows.jsonl").exists()
