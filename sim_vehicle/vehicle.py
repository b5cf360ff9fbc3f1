"""The simulated vehicle's pure core: the world at 50 Hz, the battery, and the autopilot's rules.

The tick is the configuration's ``sim.vehicle_dt_s`` (0.02 s, 50 Hz of vehicle time; in-process
runs step every ``sim.physics_dt_s`` instead), the loiter's bank its ``sim.loiter_bank_deg``
(at most ``uav.max_bank_deg``).

No sockets and no clocks here (``sim_vehicle.server`` is the loop). ``SimWorld`` is the world of
the sim server and of ``guidance.mission.run_mission`` alike (``make_scenario``,
``Camera.observe``, ``step_uav``, ``step_targets``, the fuel table, the ``AirMass``), in the
same order at every tick ``i`` (``t = i dt``): the camera frame when one is due (taken with the
bank held over the tick that just ended), then the control for the tick, the energy
``P(V, |bank|) dt`` at the airspeed, the step in the wind of the tick and the wind's step. The
random draws come from one ``numpy.random.Generator`` seeded with the run's seed: the scenario
first, then each frame's, so ``(config, seed)`` gives the same targets, tracks and measurement
noise in both (the wind's come from a stream of their own, ``AirMass``).

``Autopilot`` is what an ArduPlane in GUIDED does with the daemon's messages (AUTOPILOTS.md,
the ArduPlane SITL README): roll from SET_ATTITUDE_TARGET's quaternion when the type_mask says
so (read as ArduPlane reads it, ``bridge.profiles.arduplane_axes``; clamped to the bank limit),
held for at most ``attitude_timeout_s`` (3 s) of vehicle time, then a loiter (a constant bank
circle) until targets come back. Speed and height are its own: it never takes ``thrust`` (as an
ArduPlane whose TRIM_THROTTLE leaves the message's throttle unused), and holds the airspeed of
MAV_CMD_GUIDED_CHANGE_SPEED, slewed at the command's rate (ArduPlane's 10 m/s^2 when it gives
none), through a dead time ``speed_delay_s`` and a first-order response of time constant
``speed_tau_s``, as ArduPlane SITL's TECS was measured to answer it (18 -> 24 and 24 -> 17 m/s
steps, wings level and in +-25 deg reversals: delay 0.55-0.7 s, time constant 4.1-5.1 s).
The world flies at the scenario's altitude; MAV_CMD_GUIDED_CHANGE_ALTITUDE to that height is
accepted, to another refused (this sim has no height dynamics).

Battery failsafe, as ArduPlane's (BATT_LOW_MAH / BATT_CRT_MAH with BATT_FS_CRT_ACT = RTL, in
percent of the pack here: ``sim.battery_low_pct``, ``sim.battery_critical_pct``): the level
(``OK``, ``LOW``, ``CRITICAL``) only goes down, once below each threshold of charge remaining;
on ``CRITICAL`` the autopilot switches to RTL: it flies home (the local origin) at up to the
loiter's bank and circles there, and no longer takes attitude targets (GUIDED again, from a
ground station, is obeyed; the failsafe does not trigger twice).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from guidance.config import Config, ConfigError, whole_ticks
from guidance.cue import Prior
from guidance.models.frame import Frame
from guidance.models.fuel import FuelTable
from sim_vehicle.world import AirMass, Camera, make_scenario, step_targets, step_uav

ATTITUDE_TIMEOUT_S = 3.0               # ArduPlane's guided attitude timeout
SPEED_TAU_S = 4.5                      # first-order airspeed response (ArduPlane SITL: 4.1-5.1 s)
SPEED_DELAY_S = 0.6                    # ... after a dead time (ArduPlane SITL: 0.55-0.7 s)
DEFAULT_SLEW_M_S2 = 10.0               # ArduPlane's slew when CHANGE_SPEED gives none
ALTITUDE_TOL_M = 1.0                   # CHANGE_ALTITUDE accepted this close to the world's
PACK_VOLTAGE_V = 14.8                  # 4S LiPo, nominal, held fixed (SPEC)
PACK_CAPACITY_MAH = 5000.0
GRAVITY_M_S2 = 9.80665
RTL_FULL_BANK_ERR_RAD = math.pi / 4    # RTL: the loiter's bank from this heading error on
OK, LOW, CRITICAL = "OK", "LOW", "CRITICAL"      # battery levels, in the order they come


@dataclass
class Battery:
    """Energy from the fuel table at a fixed pack voltage: ``I = P / U``."""

    voltage_v: float = PACK_VOLTAGE_V
    capacity_mah: float = PACK_CAPACITY_MAH
    energy_j: float = 0.0
    consumed_mah: float = 0.0
    current_a: float = 0.0

    def draw(self, power_w: float, dt_s: float) -> None:
        self.energy_j += power_w * dt_s                      # E += P dt
        self.current_a = power_w / self.voltage_v            # I = P / U
        self.consumed_mah += self.current_a * dt_s / 3.6     # A s -> mAh

    @property
    def energy_wh(self) -> float:
        return self.energy_j / 3600.0

    @property
    def remaining_pct(self) -> float:
        return max(0.0, 100.0 * (1.0 - self.consumed_mah / self.capacity_mah))


@dataclass
class SimWorld:
    """Truth, camera and battery, stepped one tick (``sim.vehicle_dt_s``) at a time."""

    cfg: Config
    seed: int
    dt_s: float | None = None          # the tick; None: sim.vehicle_dt_s (run_mission: its own)
    tick: int = 0
    frame_seq: int = 0
    battery: Battery = field(default_factory=Battery)

    def __post_init__(self):
        if self.dt_s is None:
            self.dt_s = self.cfg.sim.vehicle_dt_s
        self.rng = np.random.default_rng(self.seed)
        self.scenario = make_scenario(self.cfg, self.rng)
        self.uav = self.scenario.uav
        self.targets = self.scenario.targets.copy()
        self.camera = Camera(self.cfg)
        self.air = AirMass(self.cfg.scenario, self.seed)
        self.fuel = FuelTable.of(self.cfg.fuel.table)      # fuel.table_file, or Table I
        self.frame_ticks = whole_ticks(self.cfg.camera.frame_period_s, self.dt_s,
                                    "camera.frame_period_s")
        self.step_ticks = whole_ticks(self.cfg.planner.step_s, self.dt_s, "planner.step_s")
        self.frames = 0
        self.detections = np.zeros(len(self.targets), dtype=int)

    @property
    def t_s(self) -> float:
        return self.tick * self.dt_s

    @property
    def altitude_m(self) -> float:
        return self.cfg.scenario.altitude_m

    def prior(self) -> Prior:
        """The scenario's initial tracks as a cue (what run_mission's tracker starts from)."""
        return Prior(self.scenario.track_means, self.scenario.track_covs, 0.0)

    def warm_up(self) -> None:
        """Call the compiled models once on copies (their first call loads them), leaving the
        world and its random stream untouched."""
        spare = np.random.default_rng(0)
        self.camera.observe(self.uav, self.targets, self.t_s, spare)
        step_uav(self.uav, 0.0, 0.1, self.dt_s, self.cfg)
        self.power_w(0.1)

    def frame_due(self) -> bool:
        return self.tick % self.frame_ticks == 0

    def observe(self) -> tuple[Frame, np.ndarray, int]:
        """This tick's camera frame, the mask of targets detected, and its sequence number."""
        frame, detected = self.camera.observe(self.uav, self.targets, self.t_s, self.rng)
        seq = self.frame_seq
        self.frame_seq += 1
        self.frames += 1
        self.detections += detected
        return frame, detected, seq

    def power_w(self, bank_rad: float) -> float:
        return self.fuel.power_w(self.uav.speed_m_s, bank_rad)

    def advance(self, accel_m_s2: float, bank_rad: float) -> None:
        """One tick: energy at the current airspeed and the applied bank, then the kinematics
        in the tick's wind, then the wind's step."""
        self.battery.draw(self.power_w(bank_rad), self.dt_s)
        self.uav = step_uav(self.uav, accel_m_s2, bank_rad, self.dt_s, self.cfg,
                            self.air.wind_ne_m_s)
        self.air.step(self.dt_s)
        self.targets = step_targets(self.targets, self.dt_s)
        self.tick += 1

    @property
    def ground_velocity_ne_m_s(self) -> tuple[float, float]:
        """(v_n, v_e) m/s of the UAV over the ground now: air velocity plus wind."""
        return self.air.ground_velocity(self.uav)

    @property
    def observed_pct(self) -> list[float]:
        return [float(100.0 * d / max(self.frames, 1)) for d in self.detections]


GUIDED, LOITER, RTL = "GUIDED", "LOITER", "RTL"


def battery_level(remaining_pct: float, low_pct: float, critical_pct: float) -> str:
    """The level a charge is at: below a threshold (0: none) is that level."""
    if remaining_pct < critical_pct:
        return CRITICAL
    if remaining_pct < low_pct:
        return LOW
    return OK


def rtl_bank_rad(uav, loiter_bank_rad: float) -> float:
    """RTL's bank: towards home (the local origin), proportional to the heading error and at
    most the loiter's; within two loiter radii of home, the loiter's (a circle about it).

    r = V^2 / (g tan(phi)); err = wrap(atan2(-east, -north) - heading);
    bank = phi clip(err / RTL_FULL_BANK_ERR_RAD, -1, 1).
    """
    radius_m = uav.speed_m_s ** 2 / (GRAVITY_M_S2 * math.tan(loiter_bank_rad)) \
        if loiter_bank_rad > 0 else 0.0
    if math.hypot(uav.north_m, uav.east_m) <= 2.0 * radius_m:
        return loiter_bank_rad
    err = math.remainder(math.atan2(-uav.east_m, -uav.north_m) - uav.heading_rad, 2 * math.pi)
    return loiter_bank_rad * min(max(err / RTL_FULL_BANK_ERR_RAD, -1.0), 1.0)


@dataclass
class Autopilot:
    """GUIDED: roll targets with the 3 s timeout and a loiter after it; speed and height held
    by the vehicle's own loops (see the module)."""

    cfg: Config
    attitude_timeout_s: float = ATTITUDE_TIMEOUT_S
    loiter_bank_rad: float = field(init=False)       # sim.loiter_bank_deg
    speed_tau_s: float = SPEED_TAU_S
    speed_delay_s: float = SPEED_DELAY_S
    mode: str = GUIDED
    last_target_s: float = 0.0         # the boot counts as a target: 3 s to get the first
    bank_rad: float | None = None      # the held target (None: none yet, fly level)
    speed_target_m_s: float | None = None    # commanded; None: hold the speed it has
    speed_slew_m_s2: float = DEFAULT_SLEW_M_S2
    speed_ramp_m_s: float | None = None      # the slewed target
    _ramp_history: deque = field(default_factory=deque, repr=False)   # (t_s, ramp) delayed
    loitering: bool = False
    loiter_entries: int = 0
    targets_accepted: int = 0
    targets_ignored: int = 0           # while in LOITER mode
    throttle_offered: int = 0          # targets that asked for their thrust (never taken)
    battery_level: str = OK            # OK, LOW or CRITICAL: only ever goes down

    def __post_init__(self):
        c = self.cfg
        if c.sim.loiter_bank_deg > c.uav.max_bank_deg:
            raise ConfigError(f"sim.loiter_bank_deg: must be <= uav.max_bank_deg "
                              f"({c.uav.max_bank_deg}) for the sim vehicle to fly it, "
                              f"got {c.sim.loiter_bank_deg}")
        self.loiter_bank_rad = math.radians(c.sim.loiter_bank_deg)

    def on_target(self, t_s: float, roll_rad: float, takes_roll: bool,
                  takes_throttle: bool) -> bool:
        """A SET_ATTITUDE_TARGET (already decoded and range-checked) at vehicle time t_s."""
        if self.mode != GUIDED:
            self.targets_ignored += 1
            return False
        lim = self.cfg.uav.max_bank_rad
        self.bank_rad = min(max(roll_rad, -lim), lim) if takes_roll else 0.0
        self.throttle_offered += bool(takes_throttle)
        self.last_target_s = t_s
        self.targets_accepted += 1
        return True

    def set_speed(self, speed_m_s: float, slew_m_s2: float = 0.0) -> bool:
        """MAV_CMD_GUIDED_CHANGE_SPEED: refused outside GUIDED and outside the speed limits."""
        u = self.cfg.uav
        if self.mode != GUIDED or not u.min_speed_m_s <= speed_m_s <= u.max_speed_m_s:
            return False
        self.speed_target_m_s = speed_m_s
        self.speed_slew_m_s2 = abs(slew_m_s2) if slew_m_s2 and math.isfinite(slew_m_s2) \
            else DEFAULT_SLEW_M_S2
        return True

    def set_altitude(self, height_m: float) -> bool:
        """MAV_CMD_GUIDED_CHANGE_ALTITUDE: only the world's own height (see the module)."""
        return self.mode == GUIDED and abs(height_m - self.cfg.scenario.altitude_m) \
            <= ALTITUDE_TOL_M

    def _hold_speed(self, t_s: float, speed_m_s: float, dt_s: float) -> float:
        """accel = clip((V_ramp(t - delay) - V) / tau, +-a_max), V_ramp slewing to the target."""
        if self.speed_target_m_s is None:
            return 0.0
        ramp = speed_m_s if self.speed_ramp_m_s is None else self.speed_ramp_m_s
        step = self.speed_slew_m_s2 * dt_s
        ramp += min(max(self.speed_target_m_s - ramp, -step), step)
        self.speed_ramp_m_s = ramp
        h = self._ramp_history
        h.append((t_s, ramp))
        while len(h) > 1 and h[1][0] <= t_s - self.speed_delay_s + 1e-9:
            h.popleft()
        delayed = h[0][1] if h[0][0] <= t_s - self.speed_delay_s + 1e-9 else speed_m_s
        a_max = self.cfg.uav.max_accel_m_s2
        return min(max((delayed - speed_m_s) / self.speed_tau_s, -a_max), a_max)

    def on_battery(self, remaining_pct: float) -> str | None:
        """The battery's charge at a tick: the new level if it went down (on CRITICAL with a
        critical level set: mode RTL), else None."""
        s = self.cfg.sim
        level = battery_level(remaining_pct, s.battery_low_pct, s.battery_critical_pct)
        if (OK, LOW, CRITICAL).index(level) <= (OK, LOW, CRITICAL).index(self.battery_level):
            return None
        self.battery_level = level
        if level == CRITICAL:
            self.enter_rtl()
        return level

    def enter_rtl(self) -> None:
        """Mode RTL: home and a circle there (``control``)."""
        self.mode = RTL
        self.loitering = False

    def control(self, t_s: float, speed_m_s: float, dt_s: float,
                uav=None) -> tuple[float, float, bool]:
        """(accel_m_s2, bank_rad, entered_or_left_loiter) for the tick [t_s, t_s + dt_s);
        ``uav`` (its state) is needed in RTL only."""
        if self.mode == RTL:
            if self.speed_target_m_s is None:
                self.speed_target_m_s = speed_m_s        # RTL holds the speed it had
            return self._hold_speed(t_s, speed_m_s, dt_s), \
                rtl_bank_rad(uav, self.loiter_bank_rad), False
        loiter = self.mode == LOITER or t_s - self.last_target_s > self.attitude_timeout_s
        changed = loiter != self.loitering
        if changed and loiter:
            self.loiter_entries += 1
            if self.speed_target_m_s is None:
                self.speed_target_m_s = speed_m_s        # a loiter holds the speed it had
        self.loitering = loiter
        accel = self._hold_speed(t_s, speed_m_s, dt_s)
        if loiter:
            return accel, self.loiter_bank_rad, changed
        if self.bank_rad is None:
            return accel, 0.0, changed                    # no target yet: level
        return accel, self.bank_rad, changed
