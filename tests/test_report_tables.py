"""The report's numbers, recomputed here from the raw rows with independent code."""

from __future__ import annotations

import json
import math
import sqlite3
from pathlib import Path

import numpy as np
import pytest
from scipy import stats
from test_experiment_run import InlineExecutor

from guidance.experiment.cli import main as cli_main
from guidance.experiment.report import render_report
from guidance.experiment.runner import run_sweep
from guidance.experiment.store import RUN_COLUMNS, Store
from guidance.experiment.sweep import load_sweep, sweep_from_dict

ROOT = Path(__file__).resolve().parents[1]

SWEEP = {
    "name": "report-test", "runs": 4,
    "base": {"mode": "robust", "scenario": {"duration_s": 24.0}},
    "grids": [{"mode": ["paper", "robust"], "scenario.altitude_m": [500, 1000],
               "planner.lambda2": [0, 20]}],
    "extra": [{"planner.kind": "lead_pursuit", "scenario.altitude_m": 500},
              {"planner.kind": "straight_level", "scenario.altitude_m": 500},
              {"scenario.n_targets": 2, "scenario.altitude_m": 500, "mode": "paper"},
              {"scenario.n_targets": 2, "scenario.altitude_m": 500}],
}


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    d = tmp_path_factory.mktemp("report")
    db = d / "r.sqlite"
    sweep = sweep_from_dict(SWEEP, "report-test.yaml")
    with Store.open(db) as st:
        st.add_sweep(sweep, "test", "inline")
        out = run_sweep(sweep, st, sweep.runs, InlineExecutor())
        assert out.runs_total == sweep.n_runs
        index = render_report(st, d / "out")
    return db, index


def _raw(db: Path) -> list[dict]:
    conn = sqlite3.connect(db)
    conn.row_factory = sqlite3.Row
    q = ("SELECT r.*, c.mode, c.planner, c.n_targets, c.altitude_m, c.lambda1, c.lambda2 "
         "FROM runs r JOIN configs c ON c.hash = r.config_hash")
    rows = [dict(r) for r in conn.execute(q)]
    conn.close()
    return rows


def _tables(md: str) -> dict[str, dict]:
    """{title line: {(row label, column header): cell}} for every Markdown table."""
    out, lines = {}, md.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("| ") and i + 1 < len(lines) and lines[i + 1].startswith("|---"):
            title = next(lines[j] for j in range(i - 1, -1, -1) if lines[j].strip())
            header = [c.strip() for c in line.strip("|").split("|")]
            cells = {}
            for row in lines[i + 2:]:
                if not row.startswith("|"):
                    break
                vals = [c.strip() for c in row.strip("|").split("|")]
                for h, v in zip(header[1:], vals[1:], strict=True):
                    cells[(vals[0], h)] = v
            out.setdefault(title, cells)
    return out


# independent implementations of the intervals
def _t_half(x):
    x = np.asarray(x, float)
    return stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x))


def _median_interval(x):
    xs = sorted(x)
    n = len(xs)
    r = 1
    while r + 1 <= n and sum(math.comb(n, i) for i in range(r)) / 2**n <= 0.025:
        r += 1
    r = max(1, r - 1)
    return float(np.median(xs)), xs[r - 1], xs[n - r]


def _wilson(k, n):
    z = stats.norm.ppf(0.975)
    p = k / n
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return 100 * p, 100 * max(0, c - h), 100 * min(1, c + h)


LABEL = {"nbo": None, "lead_pursuit": "lead pursuit", "straight_level": "straight & level"}


def _cells(raw, n_targets):
    groups = {}
    for r in raw:
        if r["n_targets"] != n_targets:
            continue
        label = LABEL[r["planner"]] or f"{r['lambda1']:g}:{r['lambda2']:g}"
        groups.setdefault((label, f"{r['altitude_m']:g} m {r['mode']}"), []).append(r)
    return groups


@pytest.mark.scenario
@pytest.mark.parametrize("n_targets", [1, 2])
def test_tables_match_raw_rows(rendered, n_targets):
    db, index = rendered
    md = index.read_text()
    section = md.split(f"### {n_targets} target")[1].split("### ")[0]
    tabs = _tables(section)
    by_title = {t.split(",")[0]: c for t, c in tabs.items()}
    groups = _cells(_raw(db), n_targets)
    assert groups
    for key, rows in groups.items():
        e = [r["energy_wh"] for r in rows]
        err = [r["error_m_mean"] for r in rows]
        obs = [r["observed_pct_mean"] for r in rows]
        assert len(rows) == 4
        assert by_title["Mean energy per run (Wh)"][key] == f"{np.mean(e):.2f} ± {_t_half(e):.2f}"
        assert by_title["Mean location error (m)"][key] == \
            f"{np.mean(err):.1f} ± {_t_half(err):.1f}"
        m, lo, hi = _median_interval(err)
        assert by_title["Median location error (m)"][key] == f"{m:.1f} [{lo:.1f}, {hi:.1f}]"
        title = "Frames in which a target was observed (%"
        assert by_title[title][key] == f"{np.mean(obs):.1f} ± {_t_half(obs):.1f}"
        p, lo, hi = _wilson(sum(r["all_observed"] for r in rows), len(rows))
        title = "Runs in which every target was seen at least once (%)"
        assert by_title[title][key] == f"{p:.1f} [{lo:.1f}, {hi:.1f}]"
        p, lo, hi = _wilson(sum(r["lost_at_end"] for r in rows), len(rows))
        assert by_title["Runs with a target unseen through the last 100 s (%)"][key] == \
            f"{p:.1f} [{lo:.1f}, {hi:.1f}]"
        assert by_title["Runs per cell"][key] == "4"


@pytest.mark.scenario
def test_gain_row_is_paired_on_seeds(rendered):
    db, index = rendered
    tabs = _tables(index.read_text().split("### 1 target")[1].split("### ")[0])
    energy = next(c for t, c in tabs.items() if t.startswith("Mean energy"))
    groups = _cells(_raw(db), 1)
    for alt in (500, 1000):
        for mode in ("paper", "robust"):
            col = f"{alt} m {mode}"
            a = {r["seed"]: r["energy_wh"] for r in groups[("1:0", col)]}
            b = {r["seed"]: r["energy_wh"] for r in groups[("1:20", col)]}
            d = np.array([a[s] - b[s] for s in sorted(a)])
            ea = np.mean([a[s] for s in sorted(a)])
            want = f"{100 * d.mean() / ea:.2f}% ± {100 * _t_half(d) / ea:.2f}"
            assert energy[("% gain 1:0 → 1:20", col)] == want
    assert energy[("lead pursuit", "1000 m robust")] == "—"


@pytest.mark.scenario
def test_summary_json_matches_raw_rows(rendered):
    db, index = rendered
    doc = json.loads((index.parent / "summary.json").read_text())
    raw = _raw(db)
    assert len(doc["configs"]) == len({r["config_hash"] for r in raw}) == 12
    for c in doc["configs"]:
        rows = [r for r in raw if r["config_hash"] == c["config_hash"]]
        assert c["runs"] == len(rows)
        assert c["energy_wh"][0] == pytest.approx(np.mean([r["energy_wh"] for r in rows]),
                                                  rel=1e-12)
        assert c["error_m_median"][0] == pytest.approx(
            np.median([r["error_m_mean"] for r in rows]), rel=1e-12)
    assert doc["families"][0]["differences"] == ["scenario.duration_s = 24.0"]


@pytest.mark.scenario
def test_figures_and_checks(rendered):
    _, index = rendered
    out = index.parent
    names = {p.name for p in out.glob("*.png")}
    assert {"fig1_error_vs_energy_1target.png", "fig2_error_vs_observed_1target.png",
            "fig3_error_vs_energy_2targets.png", "fig4_error_vs_observed_2targets.png"} <= names
    assert all((out / n).stat().st_size > 10_000 for n in names)
    md = index.read_text()
    assert "![Fig. 1 (paper's form)" in md
    assert "Not comparable: these runs last 24 s" in md
    assert "- Floor: lowest run energy" in md and "straight & level" in md


def _synthetic(tmp_path, energy, files=("paper.yaml",), lost=lambda cfg, seed: 0,
               error=lambda cfg, seed: 1.0):
    """The sweeps of ``files`` (400 s configurations) with made-up rows: energy(cfg, seed),
    lost_at_end(cfg, seed) and the error(cfg, seed) of every target."""
    db = tmp_path / "syn.sqlite"
    with Store.open(db) as st:
        for sweep in (load_sweep(ROOT / "configs" / name) for name in files):
            st.add_sweep(sweep, "test", "none")
            for sc in sweep.configs:
                for seed in range(5):
                    n_t = sc.cfg.scenario.n_targets
                    row = {c: 0.0 for c in RUN_COLUMNS}
                    err = error(sc.cfg, seed)
                    row.update(config_hash=sc.hash, seed=seed, energy_wh=energy(sc.cfg, seed),
                               error_m_per_target=[err] * n_t, observed_pct=[50.0] * n_t,
                               error_m_mean=err, observed_pct_mean=50.0, all_observed=1,
                               lost_at_end=lost(sc.cfg, seed), plans=100, host="x", cpu_s=0.5,
                               wall_s=0.5)
                    st.insert_run(row)
    return db


@pytest.mark.unit
def test_ratios_past_the_papers_grid_get_rows_not_the_gain(tmp_path):
    # energy falls to 1:20 (1:15 with two targets), then rises past the paper's grid
    def energy(cfg, seed):
        r = cfg.planner.lambda2
        return 12.0 - 0.04 * min(r, 20.0) + 0.002 * max(r - 20.0, 0.0) + 0.01 * seed

    db = _synthetic(tmp_path, energy, files=("robust.yaml", "robust_beyond.yaml"))
    assert cli_main(["report", str(db), str(tmp_path / "rep")]) == 0
    md = (tmp_path / "rep" / "README.md").read_text()
    one = md.split("### 1 target")[1].split("Mean location error")[0]
    labels = [r.split("|")[1].strip() for r in one.splitlines() if r.startswith("| ")][1:]
    assert labels[:10] == ["1:0", "1:1", "1:5", "1:10", "1:15", "1:20", "% gain 1:0 → 1:20",
                           "1:40", "1:80", "1:160"]
    gain = next(r for r in one.splitlines() if r.startswith("| % gain"))
    assert gain.split("|")[2].strip().startswith(f"{100 * 0.8 / 12.02:.2f}%")
    two = md.split("### 2 targets")[1].split("Mean location error")[0]
    assert "| % gain 1:0 → 1:15 |" in two
    trend = [r for r in md.splitlines() if r.startswith("- Trend: robust mode, 1 target, 500 m")]
    assert trend[0].endswith("falls monotonically; past the paper's ratios: 1:40 11.26 Wh, "
                             "1:80 11.34 Wh, 1:160 11.50 Wh")


@pytest.mark.unit
def test_lookahead_against_the_baselines_and_the_clairvoyant(tmp_path):
    """configs/lookahead_default.yaml with made-up rows: lookahead beats every baseline but
    lead pursuit (cheaper, as erring), and with two targets the clairvoyant keeps both in 3 of
    5 runs where lookahead keeps them in 2 and robust in 1: shares of 67 and 33 %."""
    def energy(cfg, seed):
        kind = cfg.planner.kind
        return {"lead_pursuit": 11.0, "nbo": 12.0 if cfg.mode == "lookahead" else 13.0}.get(
            kind, 14.0) + 0.01 * seed

    def lost(cfg, seed):
        kept = {"clairvoyant": 3, "nbo": 2 if cfg.mode == "lookahead" else 1}.get(
            cfg.planner.kind, 0)
        return int(cfg.scenario.n_targets == 2 and seed >= kept)

    def error(cfg, seed):
        return 2.0 if cfg.planner.kind in ("nbo", "lead_pursuit") else 9.0

    db = _synthetic(tmp_path, energy, files=("lookahead_default.yaml",), lost=lost, error=error)
    assert cli_main(["report", str(db), str(tmp_path / "rep")]) == 0
    md = (tmp_path / "rep" / "README.md").read_text()

    def rows(title: str) -> list[list[str]]:      # a table's body rows, cells stripped
        body = md.split(title, 1)[1].split("\n\n", 2)[1]
        return [[c.strip() for c in r.strip("|").split("|")] for r in body.splitlines()[2:]]

    la = rows("Lookahead NBO ratios at least as good")
    assert [r[:2] for r in la] == [[n, a] for n in "12" for a in ("200 m", "500 m", "1000 m")]
    for r in la:                # SLSQP, lead pursuit, vector field, greedy, one ratio for all
        assert r[2] == r[4] == r[5] == "1:400" and r[6] == "none"
        assert r[3].startswith("none (baseline 11.0")
    robust = rows("Robust NBO ratios at least as good")
    assert [r[2] for r in robust] == ["1:0, 1:20"] * 3 + ["1:0"] * 3
    share = rows("Every target seen at least once in the last 100 s")
    assert [(r[1], r[2], r[3], r[4], r[5][:4], r[6][:4], r[7]) for r in share] == [
        (a, "lookahead", "1:400", "5 / 5", "60.0", "40.0", "67 %")
        for a in ("200 m", "500 m", "1000 m")]


@pytest.mark.unit
def test_paper_comparison_table(tmp_path, capsys):
    db = _synthetic(tmp_path, lambda cfg, seed: 12.0 - 0.04 * cfg.planner.lambda2 + 0.01 * seed)
    assert cli_main(["report", str(db), str(tmp_path / "rep")]) == 0
    md = (tmp_path / "rep" / "README.md").read_text()
    tab = _tables(md.split("### Our numbers next to the paper's")[1].split("### ")[0])
    cells = next(iter(tab.values()))
    # rows keyed by their first column only: find them by scanning the markdown
    rows = [r for r in md.splitlines() if r.startswith("| 1 | 200 m |")]
    assert rows[0].split("|")[3:6] == [" 1:0 ", " 12.19 ", " 12.02 ± 0.02 "]
    assert rows[0].split("|")[6].strip() == f"{12.02 - 12.19:+.2f}"
    gain = rows[2].split("|")
    assert gain[3].strip() == "% gain 1:0 → 1:20" and gain[4].strip() == "7.20%"
    ours = 100 * 0.8 / 12.02
    assert gain[5].strip().startswith(f"{ours:.2f}%") and gain[6].strip() == \
        f"{ours - 7.2:+.2f} pp"
    two = [r for r in md.splitlines() if r.startswith("| 2 | 1000 m | 1:15 |")]
    assert two[0].split("|")[4].strip() == "11.50"
    assert cells
    assert "falls monotonically" in md


@pytest.mark.unit
def test_a_family_off_the_papers_settings_is_not_set_beside_the_paper(tmp_path):
    db = _synthetic(tmp_path, lambda cfg, seed: 11.5 + 0.01 * seed, files=("horizon.yaml",))
    assert cli_main(["report", str(db), str(tmp_path / "rep")]) == 0
    md = (tmp_path / "rep" / "README.md").read_text()
    fams = {f.splitlines()[0].split(": ", 1)[1]: f for f in md.split("\n## Family ")[1:]}
    assert set(fams) == {"default settings", "planner.horizon_steps = 15",
                         "planner.horizon_steps = 10"}
    assert "| 1 | 500 m | 1:20 | 11.20 |" in fams["default settings"]   # the paper's settings
    for h in (15, 10):
        fam = fams[f"planner.horizon_steps = {h}"]
        assert ("Not comparable: these runs differ from the paper's settings in "
                f"`planner.horizon_steps = {h}`.") in fam
        assert "| 1 | 500 m | 1:20 | 11.20 |" not in fam


def _wind_db(tmp_path):
    """configs/wind.yaml with made-up rows: the error grows with the wind, three times as
    fast unaware of it; the observed frames fall, four times as fast unaware."""
    db = tmp_path / "wind.sqlite"
    with Store.open(db) as st:
        sweep = load_sweep(ROOT / "configs" / "wind.yaml")
        st.add_sweep(sweep, "test", "none")
        for sc in sweep.configs:
            c = sc.cfg
            w, aware, n_t = c.scenario.wind_speed_m_s, c.planner.wind_aware, c.scenario.n_targets
            for seed in range(7):
                err = 4.0 + 0.1 * w * (1 if aware else 3) + 0.3 * seed + 0.01 * c.planner.lambda2
                obs = 75.0 - w * (0.5 if aware else 2.0) + seed
                row = {k: 0.0 for k in RUN_COLUMNS}
                row.update(config_hash=sc.hash, seed=seed, energy_wh=12.0 + 0.01 * w + 0.02 * seed,
                           error_m_per_target=[err] * n_t, observed_pct=[obs] * n_t,
                           error_m_mean=err, observed_pct_mean=obs,
                           all_observed=int(not (w == 12 and not aware and seed == 0)),
                           lost_at_end=0, plans=100, host="x", cpu_s=0.5, wall_s=0.5)
                st.insert_run(row)
    return db


@pytest.mark.unit
def test_the_wind_sweep_is_laid_out_against_wind_speed(tmp_path):
    db = _wind_db(tmp_path)
    assert cli_main(["report", str(db), str(tmp_path / "rep")]) == 0
    out = tmp_path / "rep"
    md = (out / "README.md").read_text()
    assert "\n## Family " not in md and md.count("\n## Wind study 1") == 1
    one = md.split("### 1 target")[1].split("### 2 targets")[0]
    tabs = _tables(one)
    med = tabs["Median location error (m), median [95% CI]"]
    seeds = np.arange(7)
    for w in (0, 4, 8, 12):
        for label, k, lam in (("NBO 1:0", 1, 0), ("NBO 1:20", 1, 20),
                              ("NBO 1:0, unaware of wind", 3, 0)):
            errs = 4.0 + 0.1 * w * k + 0.3 * seeds + 0.01 * lam
            m, lo, hi = _median_interval(list(errs))
            assert med[(label, f"wind {w} m/s")] == f"{m:.1f} [{lo:.1f}, {hi:.1f}]"
    allo = tabs["Runs in which every target was seen at least once (%), [95% Wilson CI]"]
    p, lo, hi = _wilson(6, 7)
    assert allo[("NBO 1:0, unaware of wind", "wind 12 m/s")] == f"{p:.1f} [{lo:.1f}, {hi:.1f}]"
    # what wind costs, and what knowing it is worth (rows keyed by wind and planner)
    cost = [r.split("|")[1:-1] for r in one.splitlines() if r.startswith("| 8 | NBO 1:0 |")]
    assert len(cost) == 1
    cells = [c.strip() for c in cost[0]]
    still, at8 = 4.0 + 0.9, 4.0 + 0.8 + 0.9
    assert cells[2] == f"{at8:.2f}" and cells[3] == f"{at8 / still:.2f} holds"
    assert cells[4] == "100.0" and cells[5] == "+0.0 holds"
    assert cells[7] == f"{4.0 + 2.4 + 0.9:.2f}"
    gain = 8 * (2.0 - 0.5)                                 # aware - unaware, every seed alike
    assert cells[9] == f"+{gain:.1f} ± 0.0 (7 seeds)"
    doc = json.loads((out / "summary.json").read_text())
    assert doc["configs"] == [] and len(doc["wind"]) == 40
    assert {(c["wind_speed_m_s"], c["wind_aware"]) for c in doc["wind"]} == \
        {(w, a) for w in (0.0, 4.0, 8.0, 12.0) for a in (True, False)}
    assert (out / "wind_error_energy.png").stat().st_size > 10_000


@pytest.mark.scenario
def test_a_sweep_files_part_of_a_database(rendered, tmp_path, capsys):
    """``guidance report DB DIR --sweep FILE``: only FILE's configurations, and of them only
    the seeds below its runs; the numbers are those of the raw rows so selected."""
    db, _ = rendered
    part = {"name": "report-part", "runs": 2,
            "base": {"mode": "robust", "scenario": {"duration_s": 24.0}},
            "axes": {"scenario.altitude_m": [500, 1000]},
            "grids": [{"planner.lambda2": [0, 20]}, {"planner.lambda2": [7]}]}  # 1:7 never ran
    file = tmp_path / "part.yaml"
    file.write_text(json.dumps(part))                  # YAML reads JSON
    out = tmp_path / "part"
    assert cli_main(["report", str(db), str(out), "--sweep", str(file)]) == 0
    doc = json.loads((out / "summary.json").read_text())
    want = {c.hash for c in load_sweep(file).configs if c.cfg.planner.lambda2 != 7.0}
    assert {c["config_hash"] for c in doc["configs"]} == want and len(want) == 4
    raw = [r for r in _raw(db) if r["seed"] < 2]
    for c in doc["configs"]:
        rows = [r for r in raw if r["config_hash"] == c["config_hash"]]
        assert c["runs"] == len(rows) == 2
        assert c["energy_wh"][0] == pytest.approx(np.mean([r["energy_wh"] for r in rows]),
                                                  rel=1e-12)
        assert c["error_m_median"][0] == pytest.approx(
            np.median([r["error_m_mean"] for r in rows]), rel=1e-12)
        assert c["lost_at_end_pct"][0] == pytest.approx(
            100.0 * np.mean([r["lost_at_end"] for r in rows]), rel=1e-12)
    md = (out / "README.md").read_text()
    assert "(report-part: 6 configurations x seeds 0-1, 8 of its 12 runs present)" in md
    assert "8 runs of 4 configurations" in md
    capsys.readouterr()

    # a sweep none of whose configurations ran, a missing file: one line each, nothing made
    none = tmp_path / "none.yaml"
    none.write_text(json.dumps(dict(part, grids=[{"planner.lambda2": [7]}])))
    assert cli_main(["report", str(db), str(tmp_path / "n"), "--sweep", str(none)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no runs of" in err and "none.yaml" in err
    assert not (tmp_path / "n").exists()
    assert cli_main(["report", str(db), str(tmp_path / "n"), "--sweep",
                     str(tmp_path / "missing.yaml")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "missing.yaml" in err and "Traceback" not in err
    assert not (tmp_path / "n").exists()
