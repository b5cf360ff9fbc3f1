"""``guidance sitl --vehicle arduplane|px4``: one mission on a real autopilot's SITL.

Three processes, as on a real aircraft with a companion computer:

1. the autopilot (``guidance.sitl_vehicles``: ArduPlane SITL or PX4 SITL with its SIH
   airplane), started in ``report/autopilot`` with its own instance number, booted and taken
   off to the scenario's altitude by a ground-station session that stays connected and
   records what the autopilot reports (the independent record: crash, energy);
2. the camera (``sim_vehicle.camera_node``): the simulated targets and camera, posed by the
   autopilot's own telemetry, sending DETECTION_FRAME / DETECTION to the daemon on a UDP link
   of its own (ArduPlane forwards no message it does not know); it writes the cue when it
   places the targets around the aircraft, and the truth when it ends;
3. the daemon (``guidance --mavlink <the autopilot's companion port> --camera ...``), which
   asks for GUIDED / OFFBOARD itself and flies the mission.

The mission lasts ``scenario.duration_s`` of vehicle time from the handover (the moment the
ground-station trace shows the autopilot in the daemon's control mode); then the camera is
stopped (it writes the truth), the daemon is stopped, the autopilot sent home (RTL) and
stopped. The metrics cover that window. ``AutopilotRun`` is the
same sequence in steps, for tests that break it on purpose (kill the daemon, switch to
LOITER, SIGSTOP the autopilot).
"""

from __future__ import annotations

import json
import math
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import yaml

from bridge.codec import MAV_COMP_ID_ONBOARD_COMPUTER
from bridge.link import free_udp_port
from guidance.argtypes import json_safe
from guidance.children import child_env, python_cmd, stop_process
from guidance.config import Config, with_overrides
from guidance.flight_metrics import flight_metrics, fmt, tracking_metrics
from guidance.models.fuel import FuelTable
from guidance.sitl_vehicles import SitlVehicle
from guidance.sitl_vehicles.arduplane import ArduPlaneSitl
from guidance.sitl_vehicles.px4 import Px4Sitl
from sim_vehicle.world import AirMass

VEHICLES = ("sim", "arduplane", "px4")
PROFILE = {"arduplane": "ardupilot", "px4": "px4"}
DEFAULT_AUTOPILOT_SPEEDUP = 10.0  # ArduPlane is exact at 10x; PX4's lockstep gives about 8.7x
CUE_WAIT_S = 60.0                 # wall seconds for the camera to place the targets
HANDOVER_WAIT_S = 60.0            # wall seconds for the daemon to start and take control
# wall seconds for a daemon to load and warm up: a fresh checkout's first run compiles the
# numeric kernels, which took 80 s on a loaded 2-core machine (6 s idle; cached after)
DAEMON_START_S = 300.0
CONTROL_MODE = {"arduplane": "GUIDED", "px4": "OFFBOARD"}
# PX4's SIH airplane (airframe 10041: 0.3 kg, 6 N of thrust) cannot fly the paper's 16-25 m/s:
# at full throttle it holds about 13.5 m/s level (FW_AIRSPD_MIN 10, TRIM 15, MAX 20 in its
# parameters). Its missions fly its own envelope, 10-13 m/s, with PX4 told the same.
# ArduPlane's TECS overshoots a speed step by 1-2 m/s (seen: 15.9-25.8 m/s for commands of
# 17-24) and its roll loop a reversal by 5-6 deg (seen: 35.5 deg for 30 commanded, 32.9 for
# 27, 32.3 for 26). So the daemon plans 2 m/s above the autopilot's AIRSPEED_MIN and 2.5 m/s
# below its AIRSPEED_MAX (the mission's 16/25; 23 gave 25.03 m/s once) and within 25 deg of
# bank, and what is flown stays in the mission's envelope (16-25 m/s, |roll| <= 32 deg).
# Ramping the reversals (``--bank-slew``) cut the overshoot too, but the plans assume the bank
# at once and tracking fell apart (seed 1, 45 deg/s: 70 m mean error, 7.5 % observed, against
# 21 m and 44 % at 30 deg unramped), so ArduPlane gets its steps.
AIRFRAME_ENVELOPE = {
    "arduplane": {"uav.min_speed_m_s": 18.0, "uav.max_speed_m_s": 22.5,
                  "uav.max_bank_deg": 25.0},
    "px4": {"uav.min_speed_m_s": 10.0, "uav.max_speed_m_s": 13.0,
            "uav.initial_speed_m_s": 12.0, "uav.max_bank_deg": 28.0},
}
BANK_SLEW_DEG_S = {"arduplane": 0.0, "px4": 45.0}   # PX4's reversals ramped (its roll: 28.1 deg)
# ArduPlane SITL's roll follows a bank step after 0.56 s (63 %) / 0.70 s (90 %), with 11 %
# overshoot (seed 0, 125 reversals): commanded vs flown roll is 16.4 deg RMS as sent, 5.0 deg
# 0.6 s later. Leading it by 0.6 s (``--bank-lead``) was measured on seeds 0-3, two of them
# better and two worse (mean error 19/14/22/48 m with the lead, 14-61/85-115/14/20 m without,
# on a loaded machine): not proven, so the missions fly the plan's timing, as the paper's model.
BANK_LEAD_S = {"arduplane": 0.0, "px4": 0.0}
PX4_PARAMS = {"FW_AIRSPD_TRIM": 12.0, "FW_AIRSPD_MAX": 13.0}


def airframe_config(cfg: Config, vehicle: str) -> Config:
    """``cfg`` with the speed envelope of the airframe ``vehicle`` flies (see above)."""
    env = AIRFRAME_ENVELOPE.get(vehicle)
    return cfg if env is None else with_overrides(cfg, env)
CRASH_HEIGHT_M = 5.0


class AutopilotRunFailed(RuntimeError):
    """A process of the run failed; the message says which and has its log's tail."""


def _wait_for(done: Callable[[], bool], proc: subprocess.Popen, name: str, log_path: Path,
              limit_s: float, failure: str) -> None:
    """Poll until ``done()``; ``AutopilotRunFailed`` (with the log's tail) if ``proc`` exits
    first, or if ``limit_s`` wall seconds pass (the message: "the NAME FAILURE within ...")."""
    deadline = time.monotonic() + limit_s
    while not done():
        if proc.poll() is not None:
            raise AutopilotRunFailed(f"the {name} exited with {proc.returncode}: "
                                     f"{_tail(log_path)}")
        if time.monotonic() > deadline:
            raise AutopilotRunFailed(f"the {name} {failure} within {limit_s:g} s: "
                                     f"{_tail(log_path)}")
        time.sleep(0.05)


def make_vehicle(name: str, path: str | Path, workdir: Path, instance: int,
                 speedup: float, wind_params: dict | None = None) -> SitlVehicle:
    """The launcher for ``name`` from the user's path: the ``arduplane`` binary (its
    ``plane.parm`` beside it), or PX4's directory (``bin/px4`` and ``etc/``); ArduPlane's
    simulated wind from ``wind_params`` (``arduplane_wind``)."""
    if name == "arduplane":
        binary = Path(path)
        return ArduPlaneSitl(binary, binary.parent / "plane.parm", workdir, instance,
                             speedup=speedup, params=wind_params)
    if name == "px4":
        return Px4Sitl(path, workdir, instance, speed_factor=speedup, params=PX4_PARAMS)
    raise ValueError(f"vehicle must be arduplane or px4, got {name!r}")


def arduplane_wind(cfg: Config, seed: int) -> dict:
    """ArduPlane SITL's wind for the scenario's: ``SIM_WIND_SPD`` (m/s), ``SIM_WIND_DIR``
    (deg, where it comes from: the run's own direction, drawn per seed as the bundled world
    draws it for ``random``) and ``SIM_WIND_TURB`` (its turbulence, m/s: the gust's sigma);
    none in still air."""
    sc = cfg.scenario
    if not sc.wind_on:
        return {}
    return {"SIM_WIND_SPD": sc.wind_speed_m_s,
            "SIM_WIND_DIR": round(AirMass(sc, seed).from_deg, 3),
            "SIM_WIND_TURB": sc.gust_sigma_m_s}


def check_path(name: str, path: str | Path, workdir: Path) -> None:
    """``SitlBinaryMissing`` (one line: where to get one) unless ``path`` holds the build."""
    make_vehicle(name, path, workdir, 0, DEFAULT_AUTOPILOT_SPEEDUP)   # checks, starts nothing


def _tail(path: Path, n: int = 4) -> str:
    try:
        return " | ".join(path.read_text(errors="replace").strip().splitlines()[-n:])
    except OSError:
        return "(no log)"


class AutopilotRun:
    """One mission on a SITL autopilot, step by step (see the module)."""

    def __init__(self, cfg: Config, seed: int, vehicle: str, path: str | Path, report: Path,
                 *, instance: int = 0, speedup: float | None = None):
        self.mission_cfg = cfg                    # the mission's envelope, the autopilot's limits
        self.cfg, self.seed, self.name = airframe_config(cfg, vehicle), seed, vehicle
        self.report = Path(report)
        self.speedup = speedup or DEFAULT_AUTOPILOT_SPEEDUP
        self.vehicle = make_vehicle(vehicle, path, self.report / "autopilot", instance,
                                    self.speedup, wind_params=arduplane_wind(cfg, seed))
        self.report.mkdir(parents=True, exist_ok=True)
        self._python = python_cmd
        self._env = child_env()
        self.camera: subprocess.Popen | None = None
        self.daemons: list[subprocess.Popen] = []
        self.camera_port = free_udp_port()
        self.t_takeoff_s: float | None = None
        self.t_handover_s: float | None = None    # vehicle (boot) time of the first handover
        self.station_heard: dict[str, int] = {}   # the daemon's messages, as the GCS link got

    # ---- the steps ----------------------------------------------------------------------
    def start_mission(self) -> float:
        """Take off, start the daemon (it waits for the cue), then the camera (it places the
        targets and writes the cue); the vehicle time of the handover."""
        self.takeoff()
        self.write_config()
        self.start_daemon()
        self.wait_daemon_ready()
        self.start_camera()
        return self.wait_handover()

    def takeoff(self) -> None:
        u = self.mission_cfg.uav
        self.vehicle.start()
        self.vehicle.gcs.add_listener(self._heard)
        self.t_takeoff_s = self.vehicle.takeoff(
            self.cfg.scenario.altitude_m, airspeed_min_m_s=u.min_speed_m_s,
            airspeed_max_m_s=u.max_speed_m_s, cruise_m_s=u.initial_speed_m_s) \
            if self.name == "arduplane" else self.vehicle.takeoff(self.cfg.scenario.altitude_m)

    def _heard(self, msg, state) -> None:
        """The ground-station session's reader: what of the daemon's (component 191) the
        autopilot forwarded to the station's link (the map messages, STATUSTEXT)."""
        if msg.get_srcComponent() == MAV_COMP_ID_ONBOARD_COMPUTER:
            mtype = msg.get_type()
            self.station_heard[mtype] = self.station_heard.get(mtype, 0) + 1

    def start_camera(self) -> None:
        r = self.report
        self.camera = subprocess.Popen(
            self._python("sim_vehicle.camera_node", "--pose", self.vehicle.pose_url, "--to",
                         f"udpout:127.0.0.1:{self.camera_port}", "--config",
                         r / "config.yaml", "--seed", self.seed, "--cue-out", r / "cue.yaml",
                         "--record", r / "camera.json", "--system",
                         self.vehicle.gcs.target_system),
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=open(r / "camera.log", "wb"), env=self._env)
        _wait_for(lambda: (r / "cue.yaml").exists(), self.camera, "camera", r / "camera.log",
                  CUE_WAIT_S, "placed no targets")

    def write_config(self) -> None:
        (self.report / "config.yaml").write_text(yaml.safe_dump(self.cfg.to_dict(),
                                                                sort_keys=False))

    def start_daemon(self, *extra) -> subprocess.Popen:
        """A daemon on the autopilot's companion port; the first one waits for the cue (it
        is started before the camera, so that the mission starts when the targets are
        placed, not a Python start-up later)."""
        r, n = self.report, len(self.daemons) + 1
        d = subprocess.Popen(
            self._python("guidance.daemon_cli", "--mavlink", self.vehicle.daemon_url,
                         "--camera", f"udpin:127.0.0.1:{self.camera_port}", "--autopilot",
                         PROFILE[self.name], "--target-system", self.vehicle.gcs.target_system,
                         "--sysid", self.vehicle.gcs.target_system,
                         "--config", r / "config.yaml", "--cue", r / "cue.yaml",
                         "--tlog", self.daemon_file(n, "tlog"),
                         "--record", self.daemon_file(n, "json"), "--bank-slew",
                         BANK_SLEW_DEG_S[self.name], "--bank-lead", BANK_LEAD_S[self.name],
                         "--wait-cue", CUE_WAIT_S, *extra),
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=open(self.daemon_file(n, "log"), "wb"), env=self._env)
        self.daemons.append(d)
        return d

    def wait_daemon_ready(self, backstop_s: float = DAEMON_START_S) -> None:
        """Until the newest daemon has started up and waits for the cue (its log says so)."""
        log_path = self.daemon_file(len(self.daemons), "log")
        _wait_for(lambda: "waiting up to" in log_path.read_text(errors="replace"),
                  self.daemons[-1], "daemon", log_path, backstop_s, "did not start")

    def daemon_file(self, n: int, ext: str) -> Path:
        """The record of daemon ``n`` (1, 2, ...): daemon.EXT, then daemon.2.EXT, ..."""
        return self.report / (f"daemon.{ext}" if n == 1 else f"daemon.{n}.{ext}")

    def kill_daemon(self) -> None:
        """SIGKILL the newest daemon (no goodbye: the autopilot's failsafe must act)."""
        d = self.daemons[-1]
        d.kill()
        d.wait(10)

    def check_alive(self) -> None:
        why = self.vehicle.alive()
        if why is not None:
            raise AutopilotRunFailed(why)
        if self.camera is not None and self.camera.poll() not in (None, 0):
            raise AutopilotRunFailed(f"the camera exited with {self.camera.returncode}: "
                                     f"{_tail(self.report / 'camera.log')}")
        n = len(self.daemons)          # the daemon in charge, unless it was killed on purpose
        if n and self.daemons[-1].poll() not in (None, 0, -9):
            raise AutopilotRunFailed(f"daemon {n} exited with {self.daemons[-1].returncode}: "
                                     f"{_tail(self.daemon_file(n, 'log'))}")

    @property
    def control_mode(self) -> str:
        return CONTROL_MODE[self.name]

    def wait_commanding(self, n: int, backstop_s: float = HANDOVER_WAIT_S) -> None:
        """Until daemon ``n`` (1, 2, ...) says it commands the vehicle."""
        log_path = self.daemon_file(n, "log")
        deadline = time.monotonic() + backstop_s
        while ": commanding" not in log_path.read_text(errors="replace"):
            self.check_alive()
            if time.monotonic() > deadline:
                raise AutopilotRunFailed(f"daemon {n} did not take control within "
                                         f"{backstop_s:g} s: {_tail(log_path)}")
            time.sleep(0.1)

    def in_control_mode(self) -> bool:
        """The ground-station trace shows the autopilot in the daemon's control mode."""
        return self.vehicle.mode_name() == CONTROL_MODE[self.name]

    def wait_handover(self, backstop_s: float = HANDOVER_WAIT_S) -> float:
        """Until the autopilot is in GUIDED / OFFBOARD; its vehicle time then."""
        deadline = time.monotonic() + backstop_s
        while not self.in_control_mode():
            self.check_alive()
            if self.daemons and self.daemons[-1].poll() is not None:
                raise AutopilotRunFailed(f"the daemon exited with {self.daemons[-1].returncode}"
                                         f": {_tail(self.report / 'daemon.log')}")
            if time.monotonic() > deadline:
                raise AutopilotRunFailed(f"the autopilot was not in {CONTROL_MODE[self.name]} "
                                         f"{backstop_s:g} s after the daemon started (it is in "
                                         f"{self.vehicle.mode_name()}); logs in {self.report}")
            time.sleep(0.1)
        t = self.vehicle.gcs.state().t_s
        if self.t_handover_s is None:
            self.t_handover_s = t
        return t

    def fly_for(self, vehicle_s: float, progress=None, every_s: float = 50.0) -> None:
        """Let ``vehicle_s`` of vehicle time pass (the autopilot's clock), checking that every
        process lives; progress lines every ``every_s`` vehicle seconds."""
        g = self.vehicle.gcs
        t_end = g.state().t_s + vehicle_s
        deadline = time.monotonic() + 30.0 + 3.0 * vehicle_s / self.speedup
        next_line = g.state().t_s + every_s
        while (st := g.state()).t_s < t_end:
            self.check_alive()
            if time.monotonic() > deadline:
                raise AutopilotRunFailed(f"{vehicle_s:g} s of vehicle time did not pass within "
                                         f"{deadline:.0f} s of wall time; logs in {self.report}")
            if progress is not None and st.t_s >= next_line:
                next_line += every_s
                progress(f"t={st.t_s - (self.t_handover_s or st.t_s):.0f} s: "
                         f"{self.vehicle.mode_name()}, {fmt(st.altitude_m, '.0f')} m, "
                         f"{fmt(st.airspeed_m_s)} m/s, roll "
                         f"{fmt(None if st.roll_rad is None else math.degrees(st.roll_rad))} deg")
            time.sleep(0.1)

    def stop_camera(self) -> None:
        """SIGTERM: the camera writes its record and exits."""
        if self.camera is not None and self.camera.poll() is None:
            stop_process(self.camera)

    def close(self) -> None:
        """Stop the daemons, send the aircraft home, stop the camera and the autopilot."""
        for d in self.daemons:
            stop_process(d)
        try:
            if self.vehicle.alive() is None and self.vehicle.gcs is not None:
                self.vehicle.rtl()
        except Exception as e:                        # noqa: BLE001 - going home is best effort
            (self.report / "rtl.log").write_text(f"RTL failed: {e}\n")
        self.stop_camera()
        self.trace = [] if self.vehicle.gcs is None else self.vehicle.gcs.trace()
        self.vehicle.stop()

    # ---- the record ---------------------------------------------------------------------
    def summary(self) -> dict:
        """``guidance sitl``'s summary: the tracking keys from the camera's truth and the
        first daemon's estimates, the flight keys from the daemon's flight samples, crash and
        energy from the autopilot's own record (the ground-station trace)."""
        r = self.report
        cam = json.loads((r / "camera.json").read_text())
        daemon = json.loads(self.daemon_file(1, "json").read_text())
        d = daemon["summary"]
        t0 = self.t_handover_s                            # vehicle boot time
        t1 = None if t0 is None else t0 + self.cfg.scenario.duration_s
        window = [f for f in daemon.get("flight", []) if t0 is None or t0 <= f["boot_s"] <= t1]
        fl = flight_metrics(window, self.cfg.scenario.altitude_m,
                            fuel=FuelTable.of(self.cfg.fuel.table))
        trace = [s for s in getattr(self, "trace", []) if t0 is None or t0 <= s.t_s <= t1]
        heights = [s.altitude_m for s in trace if s.altitude_m is not None]
        energy = [s.energy_wh for s in trace if getattr(s, "energy_wh", None) is not None]
        out = tracking_metrics(cam, daemon, window_s=None if t0 is None else (t0, t1))
        out.update({
            "vehicle": self.name, "speedup": self.speedup, "seed": self.seed,
            "duration_s": None if t0 is None else min(self.cfg.scenario.duration_s,
                                                      trace[-1].t_s - t0 if trace else 0.0),
            "crashed": bool(fl["crashed"] or (heights and min(heights) < CRASH_HEIGHT_M)),
            "altitude_dev_m_max": fl["altitude_dev_m_max"],
            "airspeed_m_s_min": fl["airspeed_m_s_min"], "airspeed_m_s_max": fl["airspeed_m_s_max"],
            "roll_deg_max": fl["roll_deg_max"], "roll_err_deg_median": fl["roll_err_deg_median"],
            "roll_err_deg_p90": fl["roll_err_deg_p90"],
            "roll_err_deg_p90_settled": fl["roll_err_deg_p90_settled"],
            "energy_wh": _battery_wh(energy, fl["energy_wh"]),
            "energy_table_wh": fl["energy_table_wh"],
            "handover_t_s": t0, "height_m_min": min(heights) if heights else None,
            "commands_sent": d["commands_sent"], "plans": d["plans"],
            "plan_ms_median": d["plan_ms_median"], "deadline_misses": d["deadline_misses"],
            "handover": d.get("handover"), "position_source": d.get("position_source"),
            "turn_fit": d.get("turn_fit"),
            "stale_events": d["stale_events"], "daemons": len(self.daemons),
            "station_heard_from_daemon": dict(self.station_heard),
        })
        return out


def _battery_wh(energy: list[float], daemon_wh: float | None) -> float | None:
    """Energy over the window from the autopilot's own battery: the ground-station trace,
    else the daemon's record; None where the battery model gives nothing that rises (PX4's
    SIH battery simulator drains at a fixed rate and refills itself at its minimum)."""
    wh = (energy[-1] - energy[0]) if len(energy) >= 2 else daemon_wh
    if wh is None or wh <= 0.0 or any(b < a for a, b in zip(energy, energy[1:], strict=False)):
        return None
    return wh


def fly_autopilot(cfg: Config, seed: int, vehicle: str, path: str | Path, report: Path, *,
                  speedup: float | None = None, instance: int = 0, progress=None) -> dict:
    """One mission (see the module): take off, camera, daemon, ``duration_s``, home; the
    summary, also written to ``report/summary.json``."""
    t0 = time.monotonic()
    run = AutopilotRun(cfg, seed, vehicle, path, report, instance=instance, speedup=speedup)
    try:
        run.start_mission()
        t_fly = time.monotonic()
        run.fly_for(cfg.scenario.duration_s, progress)
        flight_wall_s = time.monotonic() - t_fly
        run.stop_camera()
    finally:
        run.close()
    summary = run.summary()
    summary["wall_s"] = time.monotonic() - t0
    summary["speedup_achieved"] = (summary["duration_s"] or 0.0) / flight_wall_s  # as the sim's
    summary["report"] = str(report)
    Path(report, "summary.json").write_text(json.dumps(json_safe(summary), indent=1))
    return summary
