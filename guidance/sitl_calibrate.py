"""``guidance sitl --calibrate``: a calibration flight (``guidance calibrate``) on ArduPlane
SITL or the bundled vehicle, then its fit (``guidance fit-power``) into ``report/power.yaml``.

The sweep is ``Sweep.for_config`` of the configuration's envelope: each airspeed from
``uav.min_speed_m_s`` to ``uav.max_speed_m_s`` in about 2.5 m/s steps, at each wings level,
half and full ``uav.max_bank_deg``, held 20 s (the first at each airspeed 10 s longer), at
``scenario.altitude_m``. The fit's rows are the sweep's airspeeds and its banked column the
full bank.

- ``arduplane``: the autopilot is booted and taken off to the altitude by the ground-station
  session (``guidance.sitl_vehicles``, with ``AIRSPEED_MIN`` / ``_MAX`` set 2 m/s outside the
  sweep, so that TECS may fly every row), then ``guidance calibrate`` on its companion port
  asks for GUIDED and flies the sweep; the aircraft is sent home (RTL) after it.
- ``sim``: ``sim-vehicle`` (its clock started by the calibration's heartbeat) and ``guidance
  calibrate`` on a UDP link, as the two programs a user runs.

The calibration's tlog is ``report/calibration.tlog``; its log ``report/calibrate.log``.
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import yaml

from bridge.link import free_udp_port
from guidance.argtypes import json_safe
from guidance.calibrate import Sweep
from guidance.children import child_env, python_cmd, stop_process
from guidance.config import Config
from guidance.power_cli import fit_logs
from guidance.sitl_autopilot import AutopilotRunFailed, make_vehicle

CALIBRATING = ("sim", "arduplane")    # guidance calibrate flies the ArduPilot profile only
ENVELOPE_MARGIN_M_S = 2.0             # ArduPlane's AIRSPEED_MIN / _MAX outside the sweep
START_ALLOWANCE_S = 60.0              # wall seconds for the programs to start


def _calibrate_cmd(cfg_path: Path, sweep: Sweep, url: str, report: Path,
                   target_system: int) -> list[str]:
    """``guidance calibrate`` flying ``sweep`` (given whole: the fit's rows are its speeds)."""
    return python_cmd("guidance", "calibrate", "--mavlink", url, "--config", cfg_path,
                      "--tlog", report / "calibration.tlog", "--target-system", target_system,
                      "--speeds", ",".join(repr(float(v)) for v in sweep.speeds_m_s),
                      "--banks", ",".join(repr(float(b)) for b in sweep.banks_deg),
                      "--hold", repr(float(sweep.hold_s)), "--settle", repr(float(sweep.settle_s)))


def _wait(proc: subprocess.Popen, backstop_s: float, what: str, log_path: Path,
          alive=None) -> None:
    deadline = time.monotonic() + backstop_s
    while proc.poll() is None:
        why = alive() if alive is not None else None
        if why is not None:
            raise AutopilotRunFailed(why)
        if time.monotonic() > deadline:
            raise AutopilotRunFailed(f"{what} did not finish within {backstop_s:.0f} s of wall "
                                     f"time; its log: {log_path}")
        time.sleep(0.2)
    if proc.returncode != 0:
        tail = " | ".join(log_path.read_text(errors="replace").strip().splitlines()[-3:])
        raise AutopilotRunFailed(f"{what} exited with {proc.returncode}: {tail}")


def fly_calibration(cfg: Config, sweep: Sweep, vehicle: str, path: str | Path | None,
                    report: Path, *, speedup: float, instance: int = 0, progress=None) -> Path:
    """Fly ``sweep`` (see the module) on ``vehicle``; the calibration's tlog."""
    if vehicle not in CALIBRATING:
        raise ValueError(f"a calibration flies on {' or '.join(CALIBRATING)}, not {vehicle}")
    report.mkdir(parents=True, exist_ok=True)
    cfg_path = report / "config.yaml"
    cfg_path.write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    log_path = report / "calibrate.log"
    backstop_s = START_ALLOWANCE_S + 3.0 * sweep.duration_s / speedup
    say = progress or (lambda line: None)
    say(f"sweep: airspeeds {', '.join(f'{v:g}' for v in sweep.speeds_m_s)} m/s, banks "
        f"{', '.join(f'{b:g}' for b in sweep.banks_deg)} deg: {sweep.duration_s:g} s of flight")
    if vehicle == "sim":
        port = free_udp_port()
        cal = subprocess.Popen(_calibrate_cmd(cfg_path, sweep, f"udpin:127.0.0.1:{port}",
                                              report, 1),
                               stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                               stderr=open(log_path, "wb"), env=child_env())
        sim = subprocess.Popen(
            python_cmd("sim_vehicle.cli", "--mavlink", f"udpout:127.0.0.1:{port}", "--config",
                       cfg_path, "--speedup", speedup, "--duration", sweep.duration_s + 10.0,
                       "--start", "controller", "--start-timeout", START_ALLOWANCE_S),
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=open(report / "sim.log", "wb"), env=child_env())
        try:
            _wait(cal, backstop_s, "guidance calibrate", log_path,
                  lambda: None if sim.poll() is None else
                  f"sim-vehicle exited with {sim.returncode} (see {report / 'sim.log'})")
        finally:
            stop_process(cal)
            stop_process(sim)
        return report / "calibration.tlog"
    plane = make_vehicle(vehicle, path, report / "autopilot", instance, speedup)
    try:
        plane.start()
        u = cfg.uav
        plane.takeoff(cfg.scenario.altitude_m,
                      airspeed_min_m_s=max(1.0, min(sweep.speeds_m_s) - ENVELOPE_MARGIN_M_S),
                      airspeed_max_m_s=max(sweep.speeds_m_s) + ENVELOPE_MARGIN_M_S,
                      cruise_m_s=u.initial_speed_m_s)
        say(f"at {cfg.scenario.altitude_m:g} m; guidance calibrate takes over")
        cal = subprocess.Popen(_calibrate_cmd(cfg_path, sweep, plane.daemon_url, report,
                                              plane.gcs.target_system),
                               stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                               stderr=open(log_path, "wb"), env=child_env())
        try:
            _wait(cal, backstop_s, "guidance calibrate", log_path, plane.alive)
        finally:
            stop_process(cal)
        if plane.alive() is None:
            plane.rtl()
    finally:
        plane.stop()
    return report / "calibration.tlog"


def calibrate(cfg: Config, vehicle: str, path: str | Path | None, report: Path, *,
              speedup: float, instance: int = 0, progress=None) -> dict:
    """Fly (``fly_calibration``) and fit (``guidance.power_cli.fit_logs``): the fit's
    document, also written to ``report/calibration.json``; the table to
    ``report/power.yaml``."""
    t0 = time.monotonic()
    sweep = Sweep.for_config(cfg)
    tlog = fly_calibration(cfg, sweep, vehicle, path, report, speedup=speedup,
                           instance=instance, progress=progress)
    doc = fit_logs([str(tlog)], list(sweep.speeds_m_s), max(sweep.banks_deg),
                   report / "power.yaml")
    doc |= {"vehicle": vehicle, "speeds_m_s": list(sweep.speeds_m_s),
            "banks_deg": list(sweep.banks_deg), "hold_s": sweep.hold_s,
            "sweep_s": sweep.duration_s, "speedup": speedup, "wall_s": time.monotonic() - t0,
            "tlog": str(tlog), "table_file": str(report / "power.yaml")}
    (report / "calibration.json").write_text(json.dumps(json_safe(doc), indent=1))
    return doc
