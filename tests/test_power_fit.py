"""The aircraft's own power curve: ``fuel.table_file``, ``guidance fit-power``, ``guidance
calibrate``.

Oracles: synthetic tlogs made from a known table (not Table I) must give it back, to the
resolution of BATTERY_STATUS's current (1 cA at the pack voltage); samples the steadiness rule
must drop carry a power no cell has; the bundled sim-vehicle draws its power from its table
(Table I, or the one ``fuel.table_file`` names), so a calibration flight over the real
MAVLink path must give that table back; with no table file every run is the stored one, float
for float (figures of the code before the key existed).
"""

from __future__ import annotations

import json
import math
import struct

import numpy as np
import pytest
import yaml
from loopback_sitl import LoopbackSitl
from sitl_support import LOCALHOST, Proc, _spawn, start_sim, write_config

from bridge.dialect import fovtrack
from bridge.link import free_udp_port
from guidance.argtypes import EXIT_BAD_INPUT
from guidance.calibrate import CalibrationFlight, Sweep
from guidance.cli import main
from guidance.config import ConfigError, config_from_dict, with_overrides
from guidance.mission import run_mission
from guidance.models.fuel import FuelTable
from guidance.planner.problem import CostModel
from guidance.power_fit import FitError, SteadyRule, fit_table, steady_samples
from guidance.power_log import read_flight_logs
from guidance.power_table import PowerTable, read_power_table

pytestmark = pytest.mark.unit

VOLTAGE_V = 14.8
CURRENT_RES_W = VOLTAGE_V * 0.005       # BATTERY_STATUS current in cA: +-0.5 cA at the pack
# a table that is not Table I (so a fit cannot pass by returning the paper's)
OWN = PowerTable((15.0, 20.0, 26.0), (80.0, 92.0, 125.0), (101.0, 118.0, 160.0), 35.0)
TABLE_I = dict(speed_m_s=[14, 20, 25, 30, 35], level_w=[95, 105, 112, 119, 130],
               banked_w=[110, 120, 135, 145, 160], banked_deg=30)


def own_power(v_m_s: float, bank_rad: float, table: PowerTable = OWN) -> float:
    return FuelTable.of(table).power_w(v_m_s, bank_rad)


# ---- synthetic logs -----------------------------------------------------------------------
class _TlogFile:
    """What a MAVLink object writes, as tlog records (big-endian UNIX us, then the frame)."""

    def __init__(self, path):
        self.f = open(path, "wb")
        self.unix_s = 1.7e9

    def write(self, buf):
        self.f.write(struct.pack(">Q", int(self.unix_s * 1e6)) + bytes(buf))


def write_log(path, legs, *, current=True, component=1, climb=None, spike_w=500.0):
    """A flight of ``legs`` [(airspeed_m_s, bank_deg, hold_s)], each reached by a 6 s ramp
    from the last, at the sim's rates (ATTITUDE 20 Hz, VFR_HUD 4 Hz, BATTERY_STATUS 2 Hz).
    The power is ``own_power``, and ``spike_w`` more in the middle 2 s of each ramp (the roll
    has moved 6 deg or more by then: what the steadiness rule must drop); ``climb(t)`` gives
    VFR_HUD's climb."""
    out = _TlogFile(path)
    mav = fovtrack.MAVLink(out, srcSystem=1, srcComponent=component)
    mav.robust_parsing = True
    v0, b0, t, energy_j, mah = legs[0][0], legs[0][1], 0.0, 0.0, 0.0
    dt = 0.05
    for v1, b1, hold in legs:
        ramp = 6.0 if (v1, b1) != (v0, b0) else 0.0     # the first leg: no ramp
        for k in range(int(round((ramp + hold) / dt))):
            tau = k * dt
            f = min(tau / ramp, 1.0) if ramp else 1.0
            v, b = v0 + f * (v1 - v0), math.radians(b0 + f * (b1 - b0))
            p = own_power(v, b) + (spike_w if 2.0 <= tau < ramp - 2.0 else 0.0)
            energy_j += p * dt
            mah += p / VOLTAGE_V * dt / 3.6
            ms = int(round(t * 1000))
            out.unix_s += dt / 20                       # a sim at 20x: wall time is not used
            mav.send(mav.attitude_encode(ms, b, 0.0, 0.0, 0.0, 0.0, 0.0))
            if ms % 250 == 0:
                c = 0.0 if climb is None else climb(t)
                mav.send(mav.vfr_hud_encode(v, v, 0, 50, 800.0, c))
            if ms % 500 == 0:
                cells = [int(VOLTAGE_V * 1000)] + [65535] * 9
                amps = int(round(p / VOLTAGE_V * 100)) if current else -1
                mav.send(mav.battery_status_encode(0, 0, 0, 32767, cells, amps, int(mah),
                                                   int(energy_j / 100), 90))
            if ms % 1000 == 0:
                mav.send(mav.system_time_encode(0, ms))
            t += dt
        v0, b0 = v1, b1
    out.f.close()


def sweep_legs(speeds, banks, hold_s=20.0):
    return [(v, b * (-1) ** i, hold_s) for v in speeds for i, b in enumerate(banks)]


@pytest.fixture(scope="module")
def own_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("logs") / "own.tlog"
    write_log(path, sweep_legs((15, 17.5, 20, 23, 26), (0, 17.5, 35)))
    return path


# ---- the fit ------------------------------------------------------------------------------
def test_a_log_made_from_a_known_table_gives_it_back(own_log):
    fit = fit_table(steady_samples(read_flight_logs([own_log])), OWN.speed_m_s, 35.0)
    assert np.allclose(fit.table.level_w, OWN.level_w, atol=CURRENT_RES_W)
    assert np.allclose(fit.table.banked_w, OWN.banked_w, atol=CURRENT_RES_W)
    assert fit.rms_w <= CURRENT_RES_W and fit.table.filled == ()
    assert all(c.samples >= 10 for c in fit.cells)


def test_the_steadiness_rule_drops_ramps_and_climbs(tmp_path):
    """Ramps carry +500 W and a climb +0 W but 2 m/s: with them in, no cell would be near."""
    path = tmp_path / "climb.tlog"
    write_log(path, sweep_legs((15, 20, 26), (0, 35)),
              climb=lambda t: 2.0 if 40 < t % 60 < 50 else 0.0)
    rule = SteadyRule()
    samples = steady_samples(read_flight_logs([path]), rule)
    assert samples.power_w.max() < max(OWN.banked_w) + 1.0          # no spike came through
    fit = fit_table(samples, OWN.speed_m_s, 35.0)
    assert np.allclose(fit.table.level_w, OWN.level_w, atol=CURRENT_RES_W)
    loose = steady_samples(read_flight_logs([path]), SteadyRule(climb_tol_m_s=5.0))
    assert loose.power_w.size > samples.power_w.size                 # the climbs were cut


def test_energy_slope_when_the_battery_sends_no_current(tmp_path):
    """hJ steps of 100 J: the slope over each steady run (20 s less the window) is within 2 %."""
    path = tmp_path / "no_current.tlog"
    write_log(path, sweep_legs((15, 20, 26), (0, 35), hold_s=30.0), current=False)
    fit = fit_table(steady_samples(read_flight_logs([path])), OWN.speed_m_s, 35.0)
    got = np.array(fit.table.level_w + fit.table.banked_w)
    want = np.array(OWN.level_w + OWN.banked_w)
    assert np.all(np.abs(got / want - 1) < 0.02)


def test_cells_without_data_are_refused_or_filled_and_named(own_log):
    samples = steady_samples(read_flight_logs([own_log]))
    grid = (*OWN.speed_m_s, 32.0)                                   # never flown past 26
    with pytest.raises(FitError) as exc:
        fit_table(samples, grid, 35.0)
    assert "level 32 m/s, banked 32 m/s" in str(exc.value) and "\n" not in str(exc.value)
    assert [c.samples for c in exc.value.cells if "32" in c.name] == [0, 0]
    fit = fit_table(samples, grid, 35.0, fill=True)
    assert fit.table.filled == ("level 32 m/s", "banked 32 m/s")
    # filled by carrying the last fitted row on, linearly (second difference zero)
    for col, own in ((fit.table.level_w, OWN.level_w), (fit.table.banked_w, OWN.banked_w)):
        assert col[3] == pytest.approx(own[2] + (own[2] - own[1]) * 6.0 / 6.0, abs=0.2)
        assert np.allclose(col[:3], own, atol=CURRENT_RES_W)


def test_an_autopilot_holding_an_edge_row_a_little_fast_is_on_it(tmp_path):
    """ArduPlane SITL held 24.00-24.10 m/s for 24 asked (its TECS): samples up to 0.1 m/s past
    the grid's last row are on it, further ones outside it (never extrapolated)."""
    path = tmp_path / "fast.tlog"
    write_log(path, sweep_legs((15, 20, 26.08), (0, 35)))
    fit = fit_table(steady_samples(read_flight_logs([path])), OWN.speed_m_s, 35.0)
    assert fit.outside == 0 and all(c.samples >= 10 for c in fit.cells)
    # the edge row takes the samples' power: 0.08 m/s of the last segment's slope above it
    slope = (OWN.level_w[2] - OWN.level_w[1]) / 6.0
    assert fit.table.level_w[2] == pytest.approx(OWN.level_w[2] + 0.08 * slope, abs=0.1)
    path = tmp_path / "faster.tlog"
    write_log(path, sweep_legs((15, 20, 26.3), (0, 35)))
    with pytest.raises(FitError, match="level 26 m/s, banked 26 m/s"):
        fit_table(steady_samples(read_flight_logs([path])), OWN.speed_m_s, 35.0)


def test_a_column_never_flown_cannot_be_filled(tmp_path):
    path = tmp_path / "level.tlog"
    write_log(path, sweep_legs((15, 20, 26), (0,)))
    samples = steady_samples(read_flight_logs([path]))
    for fill in (False, True):
        with pytest.raises(FitError, match="the banked column cannot be fitted or filled"):
            fit_table(samples, OWN.speed_m_s, 35.0, fill=fill)


def test_other_components_are_not_the_vehicle(tmp_path):
    path = tmp_path / "camera.tlog"
    write_log(path, sweep_legs((15, 20), (0, 35)), component=100)
    log = read_flight_logs([path])
    assert log.battery.size == 0 and log.attitude.size == 0


# ---- the command --------------------------------------------------------------------------
def test_fit_power_writes_a_table_the_configuration_flies(own_log, tmp_path, capsys):
    out = tmp_path / "power.yaml"
    assert main(["fit-power", str(own_log), "--out", str(out), "--speeds", "15,20,26",
                 "--banked-deg", "35"]) == 0
    printed = capsys.readouterr().out
    assert "residual:" in printed and "level 15 m/s" in printed and "steady: over 4 s" in printed
    cfg = config_from_dict({"fuel": {"table_file": str(out)}})
    assert np.allclose(cfg.fuel.table.level_w, OWN.level_w, atol=CURRENT_RES_W)
    model = CostModel.from_config(cfg)
    assert np.array_equal(model.fuel.banked_w, np.array(cfg.fuel.table.banked_w))
    assert model.fuel.banked_rad == math.radians(35.0)


def test_fit_power_refuses_uncovered_cells_in_one_line(own_log, tmp_path, capsys):
    out = tmp_path / "power.yaml"
    assert main(["fit-power", str(own_log), "--out", str(out)]) == EXIT_BAD_INPUT   # Table I's
    err = capsys.readouterr()
    assert len(err.err.strip().splitlines()) == 1 and "level 35 m/s" in err.err
    assert "banked 30 m/s" in err.out and not out.exists()           # coverage, no file
    assert main(["fit-power", str(own_log), "--out", str(out), "--fill"]) == 0
    assert "level 35 m/s" in read_power_table(out).filled
    assert main(["fit-power", str(tmp_path / "none.tlog"), "--out", str(out)]) == EXIT_BAD_INPUT
    assert main(["fit-power", str(own_log), "--out", str(out), "--speeds", "20,15"]) == \
        EXIT_BAD_INPUT


# ---- fuel.table_file ----------------------------------------------------------------------
# run_mission(seed 3, 40 s) on the code before fuel.table_file: (energy_wh, error_m_mean)
STORED = [({"mode": "robust", "scenario": {"duration_s": 40}},     # the default of then
           ("0x1.4e72efb042120p+0", "0x1.7d78f13dc0c90p+2")),
          ({"mode": "paper", "planner": {"lambda2": 20.0}, "scenario": {"duration_s": 40}},
           ("0x1.3d1db12f1cf74p+0", "0x1.abf83147a1976p+2"))]


@pytest.mark.parametrize("doc,stored", STORED)
def test_no_table_file_and_table_i_as_a_file_fly_the_stored_runs(doc, stored, tmp_path):
    table_i = tmp_path / "table_i.yaml"
    table_i.write_text(yaml.safe_dump(TABLE_I))
    for fuel in ({}, {"fuel": {"table_file": None}}, {"fuel": {"table_file": str(table_i)}}):
        r = run_mission(config_from_dict({**doc, **fuel}), 3)
        assert (r.energy_wh.hex(), r.error_m_mean.hex()) == stored


def test_the_mission_energy_is_the_tables(tmp_path):
    """Twice Table I's power: the same flight (lambda2 = 0, the planner ignores power) at
    twice the energy."""
    double = tmp_path / "double.yaml"
    double.write_text(yaml.safe_dump({**TABLE_I, "level_w": [2 * p for p in TABLE_I["level_w"]],
                                      "banked_w": [2 * p for p in TABLE_I["banked_w"]]}))
    cfg = config_from_dict({"planner": {"lambda2": 0.0}, "scenario": {"duration_s": 40}})
    base = run_mission(cfg, 3)
    twice = run_mission(with_overrides(cfg, {"fuel.table_file": str(double)}), 3)
    assert twice.error_m_mean == base.error_m_mean
    assert twice.energy_wh == pytest.approx(2 * base.energy_wh, rel=1e-12)


BAD_TABLES = [
    (None, "cannot read"),
    ({**TABLE_I, "level_w": [95, 105]}, "level_w: must have one value per speed_m_s row (5)"),
    ({**TABLE_I, "speed_m_s": [14, 25, 20, 30, 35]}, "speed_m_s: must increase strictly"),
    ({**TABLE_I, "banked_w": [110, -1, 135, 145, 160]}, "banked_w: powers must be within"),
    ({**TABLE_I, "banked_deg": 95}, "banked_deg: must be within (0, 90)"),
    ({**TABLE_I, "extra": 1}, "extra: unknown key"),
    ([1, 2], "must be a mapping"),
]


@pytest.mark.parametrize("doc,says", BAD_TABLES)
def test_a_bad_table_file_is_one_line_with_the_key(doc, says, tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    if doc is not None:
        path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError) as exc:
        config_from_dict({"fuel": {"table_file": str(path)}})
    assert str(exc.value).startswith(f"fuel.table_file: {path}: ") and says in str(exc.value)
    assert main(["mission", "--set", f"fuel.table_file={path}"]) == EXIT_BAD_INPUT
    assert capsys.readouterr().err.count("\n") == 1


# ---- the calibration flight ---------------------------------------------------------------
def test_the_sweep_alternates_sides_and_stays_in_the_envelope():
    cfg = config_from_dict({})
    sweep = Sweep.for_config(cfg)
    assert sweep.speeds_m_s == (16.0, 18.25, 20.5, 22.75, 25.0)
    assert sweep.banks_deg == (0.0, 15.0, 30.0)
    banks = [b for _, b, _ in sweep.cells]
    assert all(b1 * b2 <= 0 for b1, b2 in zip(banks, banks[1:], strict=False))
    assert sweep.at(sweep.duration_s) is None and sweep.at(0.0)[0] == 0
    assert sweep.duration_s == 5 * (3 * 20.0 + 10.0)                 # settling at each speed
    assert sweep.at(29.9)[0] == 0 and sweep.at(30.0)[0] == 1
    with pytest.raises(ConfigError, match="--speeds: must be within"):
        Sweep.for_config(cfg, speeds=(12.0, 20.0))


def test_a_calibration_flight_of_the_bundled_vehicle_gives_back_table_i(tmp_path):
    """Through the real MAVLink path (the codec, Link and its tlog, the sim's server) in
    process: every cell within 1 % of Table I (measured: 0.05 % at most)."""
    cfg = config_from_dict({})
    sweep = Sweep.for_config(cfg, speeds=(16, 18, 20, 22.5, 25), hold_s=10.0, settle_s=6.0)
    tlog = tmp_path / "calibration.tlog"
    def flight(link, wall):
        return CalibrationFlight(link, sweep, cfg.scenario.altitude_m, wall_clock=wall)

    with LoopbackSitl(cfg, tlog=str(tlog), controller=flight) as rig:
        rig.fly(duration_s=sweep.duration_s + 5.0)
        assert rig.daemon.done and rig.daemon.events[-1][1] == "done"
    fit = fit_table(steady_samples(read_flight_logs([tlog])), (14.0, 20.0, 25.0), 30.0)
    paper = FuelTable.paper()
    for c in fit.cells:
        want = paper.power_w(c.speed_m_s, math.radians(30.0) if c.banked else 0.0)
        assert abs(c.power_w / want - 1) < 0.01, c


@pytest.mark.scenario
def test_guidance_calibrate_against_sim_vehicle_gives_back_the_table_it_flies(tmp_path):
    """The two programs on UDP (sim-vehicle at 25x; each cell held 16 s, which leaves at
    least 10 steady BATTERY_STATUS samples a cell on a loaded machine): the sim draws from a
    table that is not Table I (``fuel.table_file``), and ``fit-power`` of the calibration's
    tlog gives it back within 1 % in every cell."""
    own = tmp_path / "own.yaml"
    own.write_text(yaml.safe_dump(OWN.to_doc()))
    cfg = with_overrides(config_from_dict({}), {"fuel.table_file": str(own)})
    cfg_path = write_config(tmp_path, cfg)
    port = free_udp_port()
    tlog = tmp_path / "calibration.tlog"
    log = tmp_path / "calibrate.log"
    cal = Proc(_spawn("guidance", ["calibrate", "--mavlink", f"udpin:{LOCALHOST}:{port}",
                                   "--tlog", tlog, "--config", cfg_path, "--speeds",
                                   "16,20,25", "--banks", "0,30", "--hold", "16",
                                   "--settle", "8"], log), log)
    sweep_s = 3 * (2 * 16 + 8)
    sim = start_sim(tmp_path, cfg_path, f"udpout:{LOCALHOST}:{port}", speedup=25.0,
                    duration_s=sweep_s + 6)
    try:
        assert sim.wait(60.0) == 0, cal.text()
        assert cal.wait(20.0) == 0, cal.text()
    finally:
        sim.kill()
        cal.kill()
    assert "sweep done" in cal.text()
    out = tmp_path / "fit.yaml"
    assert main(["fit-power", str(tlog), "--out", str(out), "--speeds", "15,20,26",
                 "--banked-deg", "35"]) == 0
    fitted = read_power_table(out)
    for got, want in ((fitted.level_w, OWN.level_w), (fitted.banked_w, OWN.banked_w)):
        assert np.all(np.abs(np.array(got) / np.array(want) - 1) < 0.01), (got, want)


def test_a_calibration_on_px4_is_refused_in_one_line(tmp_path, capsys):
    code = main(["sitl", "--calibrate", "--vehicle", "px4", "--px4", str(tmp_path),
                 "--report", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip()
    assert code == EXIT_BAD_INPUT and "\n" not in err
    assert err.startswith("guidance sitl: --calibrate flies on sim or arduplane")
    assert not (tmp_path / "r").exists()


@pytest.mark.slow
def test_guidance_sitl_calibrate_on_the_bundled_vehicle_gives_back_table_i(tmp_path, capsys):
    """``guidance sitl --calibrate``: the envelope's sweep (16-25 m/s; 0, 15, 30 deg) flown by
    the two programs at 25x and fitted on its own rows: every cell Table I's within 1 %."""
    report = tmp_path / "cal"
    assert main(["sitl", "--calibrate", "--speedup", "25", "--report", str(report),
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert doc["speeds_m_s"] == [16.0, 18.25, 20.5, 22.75, 25.0]
    fitted = read_power_table(report / "power.yaml")
    table_i = FuelTable.paper()
    for v, lw, bw in zip(fitted.speed_m_s, fitted.level_w, fitted.banked_w, strict=True):
        assert lw == pytest.approx(table_i.power_w(v, 0.0), rel=0.01)
        assert bw == pytest.approx(table_i.power_w(v, math.radians(30.0)), rel=0.01)
