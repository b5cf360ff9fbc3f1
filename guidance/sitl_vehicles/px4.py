"""``Px4Sitl``: PX4 SITL with its SIH airplane (airframe 10041), booted and flown to a loiter.

What ``run_sih_airplane.sh`` does for instance 0, done here for instance N: a fresh
``WORKDIR/rootfs``, ``WORKDIR/bin`` with a link to ``bin/px4``, a copy of ``px4-alias.sh`` and
one ``px4-NAME`` link per line of ``px4-commands.txt`` (the start-up script calls the commands
by those names), the environment PX4_SYS_AUTOSTART=10041, PX4_SIMULATOR=sihsim,
PX4_SIM_MODEL=sihsim_airplane, PX4_SIM_SPEED_FACTOR, PX4_PARAM_SDLOG_MODE=-1 (no flight log),
then ``WORKDIR/bin/px4 -d -i N -w WORKDIR/rootfs PX4_DIR/etc``. Nothing is written into
``px4_dir``. The system id is N + 1 (the start-up script sets MAV_SYS_ID).

Links of instance N (``etc/init.d-posix/px4-rc.mavlink``), all on 127.0.0.1:

- GCS: listens on UDP 18570 + N and sends to 14550, the same port for every instance. PX4
  takes the address and port of the first datagram it hears from localhost as its partner
  and sends there from then on, never re-learning it (``mavlink_receiver.cpp``,
  ``set_client_source_initialized``). So this launcher's session talks
  ``udpout:127.0.0.1:18570+N`` from an ephemeral port of its own, first thing after start,
  and never needs 14550 (checked: all telemetry and ACKs come back to it). The same session
  must stay open for the life of the process: a second one (a new port) would hear nothing.
- Onboard / API (``daemon_url``): listens on 14580 + N, sends to 14540 + N.
- Payload (camera, ``pose_url``): listens on 14280 + N, sends to 14030 + N at a data rate of
  4000 B/s (its streams are scaled to fit).

Boot and takeoff: trim the GCS link's 50 Hz streams (they run in vehicle time, about 8.7 x
wall at speed factor 10); wait for a position; MAV_CMD_NAV_TAKEOFF with param7 = home AMSL +
``altitude_m`` and arm, both resent until accepted (refused while the estimator settles); a
runway takeoff, then AUTO.LOITER at the altitude; done when the heartbeat shows AUTO.LOITER
and the altitude is within ``tolerance_m``.
"""

from __future__ import annotations

import logging
import math
import os
import shutil
from pathlib import Path

from guidance.sitl_vehicles.gcs import GcsSession
from guidance.sitl_vehicles.launcher import SitlVehicle, SitlVehicleError, require_file

log = logging.getLogger(__name__)

AIRFRAME_SIH_AIRPLANE = 10041
BUILD_HINT = ("build PX4 for SITL (in PX4-Autopilot: make px4_sitl_default; the binary is "
              "build/px4_sitl_default/bin/px4 and the ROMFS build/px4_sitl_default/etc) and "
              "pass the directory holding bin/px4, etc/ and px4-commands.txt")

# custom_mode = main << 16 | sub << 24 (px4_custom_mode.h)
MAIN_MODES = {"MANUAL": 1, "ALTCTL": 2, "POSCTL": 3, "AUTO": 4, "ACRO": 5, "OFFBOARD": 6,
              "STABILIZED": 7}
AUTO_SUB_MODES = {"READY": 1, "TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5, "LAND": 6}
MODES = {**{k: (v, 0) for k, v in MAIN_MODES.items() if k != "AUTO"},
         **{k: (MAIN_MODES["AUTO"], v) for k, v in AUTO_SUB_MODES.items()}}

# GCS-link streams: the rate we want (Hz of vehicle time), None = off.
GCS_STREAMS_HZ = {"ATTITUDE": 10, "GLOBAL_POSITION_INT": 5, "VFR_HUD": 5, "SYS_STATUS": 2,
                  "BATTERY_STATUS": 1, "HOME_POSITION": 0.5, "ATTITUDE_QUATERNION": None,
                  "ATTITUDE_TARGET": None, "LOCAL_POSITION_NED": None,
                  "POSITION_TARGET_LOCAL_NED": None, "POSITION_TARGET_GLOBAL_INT": None,
                  "SERVO_OUTPUT_RAW": None, "RC_CHANNELS": None, "OPTICAL_FLOW_RAD": None,
                  "HIGHRES_IMU": None, "ODOMETRY": None, "TIMESYNC": None, "GPS_RAW_INT": None,
                  "ALTITUDE": None, "SCALED_PRESSURE": None, "NAV_CONTROLLER_OUTPUT": None,
                  "OPEN_DRONE_ID_LOCATION": None, "OPEN_DRONE_ID_SYSTEM": None,
                  "DISTANCE_SENSOR": None, "ESTIMATOR_STATUS": None, "VIBRATION": None}
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_COMPONENT_ARM_DISARM = 400


def custom_mode(main: int, sub: int = 0) -> int:
    """The HEARTBEAT custom_mode PX4 reports for (main mode, sub mode)."""
    if not (0 <= main <= 255 and 0 <= sub <= 255):
        raise ValueError(f"PX4 main and sub modes are 0..255, got {main}, {sub}")
    return (main << 16) | (sub << 24)


def decode_custom_mode(value: int) -> tuple[int, int]:
    """(main mode, sub mode) of a HEARTBEAT custom_mode."""
    return (value >> 16) & 0xFF, (value >> 24) & 0xFF


def mode_name(value: int | None) -> str | None:
    if value is None:
        return None
    for name, (main, sub) in MODES.items():
        if custom_mode(main, sub) == value:
            return name
    main, sub = decode_custom_mode(value)
    return f"main {main} sub {sub}"


def link_ports(instance: int) -> dict[str, int]:
    """UDP ports of instance N: what PX4 listens on (``*_local``) and sends to (``*_remote``)."""
    return {"gcs_local": 18570 + instance, "gcs_remote": 14550,
            "onboard_local": 14580 + instance, "onboard_remote": 14540 + instance,
            "payload_local": 14280 + instance, "payload_remote": 14030 + instance,
            "gimbal_local": 13030 + instance, "gimbal_remote": 13280 + instance,
            "sih_local": 19450 + instance}


class Px4Sitl(SitlVehicle):
    """One PX4 SIH airplane process (``-i instance``) and the GCS session that flies it.

    ``px4_dir``: holds ``bin/px4``, ``bin/px4-alias.sh``, ``px4-commands.txt`` and ``etc/``;
    ``workdir``: a scratch directory of its own; ``speed_factor``: PX4_SIM_SPEED_FACTOR (10
    gives about 8.7 x wall time on 2 cores).
    """

    name = "px4"

    def __init__(self, px4_dir: Path | str, workdir: Path | str, instance: int,
                 speed_factor: float = 10, params: dict[str, float] | None = None):
        super().__init__(workdir, instance)
        if not 1 <= speed_factor <= 50:
            raise ValueError(f"speed_factor must be 1..50, got {speed_factor}")
        self.px4_dir = Path(px4_dir).expanduser().resolve()
        self.binary = require_file(self.px4_dir / "bin" / "px4", "PX4 SITL binary", BUILD_HINT,
                                   executable=True)
        self.commands_file = require_file(self.px4_dir / "px4-commands.txt",
                                          "PX4 command list", BUILD_HINT)
        self.alias_file = require_file(self.px4_dir / "bin" / "px4-alias.sh", "px4-alias.sh",
                                       BUILD_HINT)
        if not (self.px4_dir / "etc" / "init.d-posix" / "rcS").is_file():
            raise SitlVehicleError(f"PX4 ROMFS not found at {self.px4_dir / 'etc'}: {BUILD_HINT}")
        self.speed_factor = speed_factor
        self.params = dict(params or {})
        self.ports = link_ports(instance)
        self.udp_ports = tuple(self.ports[k] for k in ("gcs_local", "onboard_local",
                                                        "payload_local", "gimbal_local"))
        self.gcs_url = f"udpout:127.0.0.1:{self.ports['gcs_local']}"
        self.daemon_url = f"udpin:127.0.0.1:{self.ports['onboard_remote']}"
        self.pose_url = f"udpin:127.0.0.1:{self.ports['payload_remote']}"

    @property
    def system_id(self) -> int:
        return self.instance + 1

    def _backstop(self, vehicle_s: float) -> float:
        return 30.0 + vehicle_s * 3.0 / self.speed_factor

    # ---- process ------------------------------------------------------------------------
    def _prepare(self) -> None:
        super()._prepare()
        rootfs, bindir = self.workdir / "rootfs", self.workdir / "bin"
        shutil.rmtree(rootfs, ignore_errors=True)       # fresh parameters and dataman
        rootfs.mkdir(parents=True)
        bindir.mkdir(exist_ok=True)
        _link(bindir / "px4", self.binary)
        shutil.copyfile(self.alias_file, bindir / "px4-alias.sh")
        for name in self.commands_file.read_text().split():
            _link(bindir / name, Path("px4"))
        # PX4's ROMFS, copied: its camera (onboard payload) link gets 400 kB/s instead of the
        # 4 kB/s it starts with, which cannot carry a 20 Hz pose to a camera process at 5x
        etc = self.workdir / "etc"
        shutil.rmtree(etc, ignore_errors=True)
        shutil.copytree(self.px4_dir / "etc", etc)
        rc = etc / "init.d-posix" / "px4-rc.mavlink"
        text = rc.read_text()
        payload = "-u $udp_onboard_payload_port_local -r 4000 "
        if payload in text:
            rc.write_text(text.replace(payload, "-u $udp_onboard_payload_port_local -r 400000 "))
        else:
            log.warning("px4: the camera link's data rate was not found in %s: left as PX4 "
                        "sets it (a camera process may get too few poses)", rc)

    def _command(self) -> list[str]:
        return [str(self.workdir / "bin" / "px4"), "-d", "-i", str(self.instance), "-w",
                str(self.workdir / "rootfs"), str(self.workdir / "etc")]

    def _env(self) -> dict[str, str]:
        env = {k: v for k, v in os.environ.items() if not k.startswith("PX4_")}
        env.update(PX4_SYS_AUTOSTART=str(AIRFRAME_SIH_AIRPLANE), PX4_SIMULATOR="sihsim",
                   PX4_SIM_MODEL="sihsim_airplane", PX4_SIM_SPEED_FACTOR=f"{self.speed_factor:g}",
                   PX4_PARAM_SDLOG_MODE="-1")
        env.update({f"PX4_PARAM_{k}": f"{v:g}" for k, v in self.params.items()})
        return env

    def start(self, connect_backstop_s: float = 60.0) -> None:
        """Run PX4 and open the GCS session on its GCS port (answered from our own port)."""
        super().start()
        self.gcs = GcsSession(self.gcs_url, heartbeat_hz=2.0, alive=self.alive,
                              name=f"px4-{self.instance}").start(connect_backstop_s)
        self._session_ready(GCS_STREAMS_HZ, 60, connect_backstop_s)

    # ---- flight -------------------------------------------------------------------------
    def mode_name(self) -> str | None:
        return mode_name(self._gcs().state().custom_mode)

    def set_mode(self, name: str, vehicle_timeout_s: float = 20.0) -> None:
        """Switch to ``name`` (MODES: LOITER, RTL, OFFBOARD, ...) and wait for the heartbeat.

        OFFBOARD is refused unless setpoints have streamed for a second.
        """
        if name not in MODES:
            raise ValueError(f"unknown PX4 mode {name!r}; known: {', '.join(MODES)}")
        main, sub = MODES[name]
        self._gcs().set_mode(custom_mode(main, sub), command_params=(1, main, sub),
                             vehicle_timeout_s=vehicle_timeout_s,
                             wall_backstop_s=self._backstop(vehicle_timeout_s))

    def takeoff(self, altitude_m: float, tolerance_m: float = 10.0,
                arm_timeout_s: float = 120.0, climb_timeout_s: float | None = None) -> float:
        """Runway takeoff to ``altitude_m`` above home, then AUTO.LOITER; the vehicle time
        (s) at which it loiters within ``tolerance_m`` of the altitude."""
        if not 10 <= altitude_m <= 2000:
            raise ValueError(f"altitude_m must be 10..2000, got {altitude_m}")
        g = self._gcs()
        st = g.wait_until(lambda s: s.home_amsl_m is not None and s.altitude_amsl_m != 0,
                          arm_timeout_s, self._backstop(arm_timeout_s), "a global position")
        t0 = st.t_s
        takeoff_mode = custom_mode(*MODES["TAKEOFF"])
        while True:
            home_amsl_m = g.state().home_amsl_m
            # PX4 1.16 switches to AUTO.TAKEOFF but sends no COMMAND_ACK for NAV_TAKEOFF:
            # the heartbeat is the answer.
            g.command_long(MAV_CMD_NAV_TAKEOFF, (-1, 0, 0, math.nan, math.nan, math.nan,
                                                 home_amsl_m + altitude_m), wait_ack=False)
            try:
                g.wait_until(lambda s: s.custom_mode == takeoff_mode, 3.0, self._backstop(3.0),
                             "AUTO.TAKEOFF")
                r_arm = g.command_long(MAV_CMD_COMPONENT_ARM_DISARM, (1,), check=False,
                                       what="arm")
                if r_arm == 0:
                    break
            except SitlVehicleError:
                r_arm = None
            if g.state().t_s - t0 > arm_timeout_s:
                raise SitlVehicleError(
                    f"px4: takeoff / arm (result {r_arm}) not accepted for {arm_timeout_s:.0f} s"
                    f" of vehicle time (mode {self.mode_name()}; last STATUSTEXTs: "
                    f"{[t.text for t in g.statustexts()[-3:]]})")
            g.wait_vehicle_s(2.0, self._backstop(2.0))
        log.info("px4: takeoff to %.0f m above home (%.1f m AMSL) accepted at t=%.1f s",
                 altitude_m, home_amsl_m, g.state().t_s)
        climb_timeout_s = climb_timeout_s or altitude_m / 2.0 + 90.0
        loiter = custom_mode(*MODES["LOITER"])
        st = g.wait_until(lambda s: s.custom_mode == loiter and s.altitude_m is not None
                          and abs(s.altitude_m - altitude_m) <= tolerance_m, climb_timeout_s,
                          self._backstop(climb_timeout_s),
                          f"AUTO.LOITER at {altitude_m:.0f} +/- {tolerance_m:.0f} m")
        log.info("px4: loitering at %.0f m at t=%.1f s", st.altitude_m, st.t_s)
        return st.t_s

    def rtl(self) -> None:
        """AUTO.RTL: it flies home and loiters (or lands, as RTL_TYPE says)."""
        self.set_mode("RTL")


def _link(path: Path, target: Path) -> None:
    """``ln -sf target path``."""
    if path.is_symlink() or path.exists():
        path.unlink()
    path.symlink_to(target)
