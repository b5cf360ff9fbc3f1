"""``ArduPlaneSitl``: ArduPilot's own ArduPlane SITL binary, booted and flown to a loiter.

Instance N listens on TCP 5760 + 10 N (SERIAL0: the binary waits there for a client before its
clock starts; this launcher's GCS session takes it), 5762 + 10 N (SERIAL1: ``daemon_url``) and
5763 + 10 N (SERIAL2: ``pose_url``, for a camera process that reads the pose). ArduPlane
forwards known messages between its links but not ids it does not know, so a camera speaking
the fovtrack dialect needs a link of its own to the daemon.

Boot and takeoff (vehicle times measured at ``--speedup 10``, which is exact):

1. ``--defaults plane.parm,<workdir>/fovtrack.parm -w``: the overlay sets ``FLTMODE_CH 0``.
   The trap it removes: SITL's default RC input has channel 8 at 1800, which selects
   ``FLTMODE6`` (MANUAL in plane.parm) when the mode switch is first read, a little after
   boot, and overrides any mode asked for before; with no mode channel the switch is never
   read (a MAVLink mode change is then the only way to change mode).
2. GCS heartbeat, message intervals, PARAM_SET of AIRSPEED_MIN / AIRSPEED_MAX /
   AIRSPEED_CRUISE (the mission envelope) and TKOFF_ALT, each confirmed by its PARAM_VALUE.
3. Wait for SYS_STATUS to report the pre-arm check healthy (EKF and GPS: at t = 23 s).
4. DO_SET_MODE TAKEOFF (13), confirmed by the heartbeat, then arm (retried: arming can be
   refused for a few seconds after the pre-arm bit sets; armed at t = 24 s). TAKEOFF climbs
   at about 4.6 m/s (197 m at t = 67 s for 200 m) and then circles at TKOFF_ALT, staying in
   TAKEOFF mode.
5. Done when the altitude is within ``tolerance_m`` of the target for 3 s of vehicle time
   (or the heartbeat shows LOITER, 12).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

from guidance.sitl_vehicles.gcs import GcsSession
from guidance.sitl_vehicles.launcher import (
    SitlVehicle,
    SitlVehicleError,
    require_file,
    tcp_listening,
)

log = logging.getLogger(__name__)

MODES = {"MANUAL": 0, "CIRCLE": 1, "STABILIZE": 2, "FBWA": 5, "FBWB": 6, "CRUISE": 7,
         "AUTO": 10, "RTL": 11, "LOITER": 12, "TAKEOFF": 13, "GUIDED": 15}
MODE_NAMES = {v: k for k, v in MODES.items()}
DEFAULT_HOME = "-35.363261,149.165230,584,353"        # lat, lon, alt AMSL m, heading deg
BUILD_HINT = ("build one with ArduPilot's 'Building for SITL' guide "
              "(./waf configure --board sitl && ./waf plane; the binary is build/sitl/bin/"
              "arduplane) and pass its path")
# Parameters set at boot, before the RC mode switch is first read (see the module notes).
# FLTMODE_CH 0: RC channel 8 would select MANUAL; SERIAL1/2 (the daemon's and the camera's
# ports) at 921600 baud: SITL's TCP ports drain at their baud rate in vehicle time, and at the
# default 57600 a backlog (a client slow to start reading) never clears
BOOT_PARAMS = {"FLTMODE_CH": 0, "SERIAL1_BAUD": 921, "SERIAL2_BAUD": 921}
STREAMS_HZ = {"ATTITUDE": 10, "GLOBAL_POSITION_INT": 5, "VFR_HUD": 5, "SYS_STATUS": 2,
              "BATTERY_STATUS": 1, "HOME_POSITION": 0.5, "SYSTEM_TIME": 1}

MAV_CMD_COMPONENT_ARM_DISARM = 400


def serial_ports(instance: int) -> tuple[int, int, int]:
    """TCP ports of SERIAL0 (GCS), SERIAL1 (daemon), SERIAL2 (pose) for ``-I instance``."""
    base = 5760 + 10 * instance
    return base, base + 2, base + 3


class ArduPlaneSitl(SitlVehicle):
    """One ArduPlane SITL process (``-I instance``) and the GCS session that flies it.

    ``binary``: the SITL build (``arduplane``); ``defaults_parm``: ArduPilot's
    ``Tools/autotest/models/plane.parm``; ``workdir``: a scratch directory of its own (eeprom,
    logs). ``speedup``: vehicle seconds per wall second (exact at 10).
    """

    name = "arduplane"

    def __init__(self, binary: Path | str, defaults_parm: Path | str, workdir: Path | str,
                 instance: int, speedup: float = 10, home: str = DEFAULT_HOME,
                 params: dict | None = None):
        super().__init__(workdir, instance)
        self.params = dict(params or {})          # set at boot, after BOOT_PARAMS
        if not 0.1 <= speedup <= 100:
            raise ValueError(f"speedup must be 0.1..100, got {speedup}")
        if len(home.split(",")) != 4:
            raise ValueError(f"home must be 'lat,lon,alt_m,heading_deg', got {home!r}")
        self.binary = require_file(binary, "ArduPlane SITL binary", BUILD_HINT, executable=True)
        self.defaults_parm = require_file(defaults_parm, "ArduPlane SITL defaults (plane.parm)",
                                          "it is ArduPilot's Tools/autotest/models/plane.parm")
        self.speedup = speedup
        self.home = home
        self.tcp_ports = serial_ports(instance)
        self.gcs_url, self.daemon_url, self.pose_url = (f"tcp:127.0.0.1:{port}"
                                                        for port in self.tcp_ports)

    @property
    def wall_backstop_factor(self) -> float:
        """Wall seconds allowed per vehicle second (the speedup, with a margin of 3)."""
        return 3.0 / self.speedup

    # ---- process ------------------------------------------------------------------------
    def _prepare(self) -> None:
        super()._prepare()
        lines = [f"{k} {v}" for k, v in {**BOOT_PARAMS, **self.params}.items()]
        (self.workdir / "fovtrack.parm").write_text("\n".join(lines) + "\n")

    def _command(self) -> list[str]:
        return [str(self.binary), "--model", "plane", "--speedup", f"{self.speedup:g}",
                "--defaults", f"{self.defaults_parm},{self.workdir / 'fovtrack.parm'}",
                "--home", self.home, "-I", str(self.instance), "-w"]

    def start(self, connect_backstop_s: float = 30.0) -> None:
        """Run the binary and connect the GCS session to SERIAL0 (which starts its clock)."""
        super().start()
        self.gcs = GcsSession(self.gcs_url, alive=self.alive, name=f"arduplane-{self.instance}")
        deadline = time.monotonic() + connect_backstop_s
        while not tcp_listening(self.tcp_ports[0]):
            why = self.alive()
            if why is not None:
                raise SitlVehicleError(why)
            if time.monotonic() > deadline:
                raise SitlVehicleError(f"arduplane: SERIAL0 (TCP {self.tcp_ports[0]}) not "
                                       f"listening {connect_backstop_s:.0f} s after start "
                                       f"({self.log_tail()})")
            time.sleep(0.1)
        self.gcs.start(connect_backstop_s)
        self._session_ready(STREAMS_HZ, 30, connect_backstop_s)

    # ---- flight -------------------------------------------------------------------------
    def _backstop(self, vehicle_s: float) -> float:
        return 30.0 + vehicle_s * self.wall_backstop_factor

    def set_mode(self, name: str, vehicle_timeout_s: float = 20.0) -> None:
        """Switch to mode ``name`` (MODES) and wait for the heartbeat to show it."""
        if name not in MODES:
            raise ValueError(f"unknown ArduPlane mode {name!r}; known: {', '.join(MODES)}")
        self._gcs().set_mode(MODES[name], vehicle_timeout_s=vehicle_timeout_s,
                             wall_backstop_s=self._backstop(vehicle_timeout_s))

    def mode_name(self) -> str | None:
        cm = self._gcs().state().custom_mode
        return None if cm is None else MODE_NAMES.get(cm, str(cm))

    def takeoff(self, altitude_m: float, airspeed_min_m_s: float = 16,
                airspeed_max_m_s: float = 25, cruise_m_s: float = 20,
                tolerance_m: float = 10.0, prearm_timeout_s: float = 120.0,
                climb_timeout_s: float | None = None) -> float:
        """Take off in TAKEOFF mode and wait until it loiters near ``altitude_m`` above home.

        Sets the airspeed envelope first (ArduPlane's TECS flies cruise_m_s). Returns the
        vehicle time (s) at which it was there. ``climb_timeout_s`` defaults to the climb at
        2.5 m/s plus 60 s.
        """
        if not 10 <= altitude_m <= 2000:
            raise ValueError(f"altitude_m must be 10..2000, got {altitude_m}")
        if not 0 < airspeed_min_m_s <= cruise_m_s <= airspeed_max_m_s:
            raise ValueError("need 0 < airspeed_min_m_s <= cruise_m_s <= airspeed_max_m_s, got "
                             f"{airspeed_min_m_s}, {cruise_m_s}, {airspeed_max_m_s}")
        g = self._gcs()
        for name, value in (("AIRSPEED_MIN", airspeed_min_m_s), ("AIRSPEED_MAX", airspeed_max_m_s),
                            ("AIRSPEED_CRUISE", cruise_m_s), ("TKOFF_ALT", altitude_m)):
            g.set_param(name, value)
        st = g.wait_until(lambda s: s.prearm_ok, prearm_timeout_s,
                          self._backstop(prearm_timeout_s), "pre-arm checks healthy (SYS_STATUS)")
        log.info("arduplane: pre-arm healthy at t=%.1f s", st.t_s)
        self.set_mode("TAKEOFF")
        self._arm(60.0)
        log.info("arduplane: armed in TAKEOFF at t=%.1f s", g.state().t_s)
        climb_timeout_s = climb_timeout_s or altitude_m / 2.5 + 60.0
        st = g.wait_until(lambda s: s.altitude_m is not None
                          and abs(s.altitude_m - altitude_m) <= tolerance_m,
                          climb_timeout_s, self._backstop(climb_timeout_s),
                          f"altitude {altitude_m:.0f} +/- {tolerance_m:.0f} m")
        t_near = st.t_s
        st = g.wait_until(lambda s: s.custom_mode == MODES["LOITER"]
                          or (s.t_s - t_near >= 3.0 and abs(s.altitude_m - altitude_m)
                              <= tolerance_m), 60, self._backstop(60),
                          "a loiter near the takeoff altitude")
        log.info("arduplane: at %.0f m in %s at t=%.1f s", st.altitude_m, self.mode_name(),
                 st.t_s)
        return st.t_s

    def _arm(self, vehicle_timeout_s: float) -> None:
        """MAV_CMD_COMPONENT_ARM_DISARM 1 until the heartbeat says armed."""
        g = self._gcs()
        t0 = g.state().t_s
        while not g.state().armed:
            g.command_long(MAV_CMD_COMPONENT_ARM_DISARM, (1,), check=False, what="arm")
            try:
                g.wait_until(lambda s: s.armed, 3.0, self._backstop(3.0), "armed")
            except SitlVehicleError:
                if g.state().t_s - t0 > vehicle_timeout_s:
                    raise
        if self.mode_name() != "TAKEOFF":
            raise SitlVehicleError(f"arduplane: armed but in {self.mode_name()}, not TAKEOFF")

    def rtl(self) -> None:
        """Return to launch (mode RTL, 11): it flies home and loiters there."""
        self.set_mode("RTL")
