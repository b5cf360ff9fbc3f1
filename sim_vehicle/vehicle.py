"""The simulated vehicle's pure core: the world at 50 Hz, the battery, and the autopilot's rules.

No sockets and no clocks here (``sim_vehicle.server`` is the loop). ``SimWorld`` steps the same
functions as ``guidance.mission.run_mission`` (``make_scenario``, ``Camera.observe``,
``step_uav``, ``step_targets``, the fuel table) and in the same order at every tick ``i``
(``t = i dt``): the camera frame when one is due (taken with the bank held over the tick that
just ended), then the control for the tick, the energy ``P(V, |bank|) dt`` and the step. The
random draws come from one ``numpy.random.Generator`` seeded like ``run_mission``'s: the
scenario first, then each frame's, so ``(config, seed)`` gives the same targets, tracks and
measurement noise in both.

``Autopilot`` is what an ArduPlane in GUIDED does with SET_ATTITUDE_TARGET (AUTOPILOTS.md):
roll from the quaternion (clamped to the bank limit) and throttle from ``thrust`` when the
type_mask says so (read as ArduPlane reads it, ``bridge.profiles.arduplane_axes``), the thrust
turned into a forward acceleration by the inverse of ``guidance.thrust.ThrustModel``; each
target held for at most ``attitude_timeout_s`` (3 s) of vehicle time, then a loiter: a constant
bank circle at the loiter bank, holding speed, until targets come back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from guidance.config import Config, whole_ticks
from guidance.cue import Prior
from guidance.models.fuel import FuelTable
from guidance.thrust import ThrustModel
from guidance.tracker import Frame
from sim_vehicle.world import Camera, make_scenario, step_targets, step_uav

PHYSICS_DT_S = 0.02                    # 50 Hz of vehicle time
ATTITUDE_TIMEOUT_S = 3.0               # ArduPlane's guided attitude timeout
LOITER_BANK_DEG = 20.0
SPEED_HOLD_TAU_S = 2.0                 # loiter: accel = (V_target - V) / tau, clipped
PACK_VOLTAGE_V = 14.8                  # 4S LiPo, nominal, held fixed (SPEC)
PACK_CAPACITY_MAH = 5000.0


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
    """Truth, camera and battery, stepped one 50 Hz tick at a time."""

    cfg: Config
    seed: int
    dt_s: float = PHYSICS_DT_S
    tick: int = 0
    frame_seq: int = 0
    battery: Battery = field(default_factory=Battery)

    def __post_init__(self):
        self.rng = np.random.default_rng(self.seed)
        self.scenario = make_scenario(self.cfg, self.rng)
        self.uav = self.scenario.uav
        self.targets = self.scenario.targets.copy()
        self.camera = Camera(self.cfg)
        self.fuel = FuelTable.paper()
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
        """One tick: energy at the current speed and the applied bank, then the kinematics."""
        self.battery.draw(self.power_w(bank_rad), self.dt_s)
        self.uav = step_uav(self.uav, accel_m_s2, bank_rad, self.dt_s, self.cfg)
        self.targets = step_targets(self.targets, self.dt_s)
        self.tick += 1

    @property
    def observed_pct(self) -> list[float]:
        return [float(100.0 * d / max(self.frames, 1)) for d in self.detections]


GUIDED, LOITER = "GUIDED", "LOITER"


@dataclass
class Autopilot:
    """GUIDED attitude targets with the 3 s timeout and a constant-bank loiter after it."""

    cfg: Config
    thrust: ThrustModel
    attitude_timeout_s: float = ATTITUDE_TIMEOUT_S
    loiter_bank_rad: float = math.radians(LOITER_BANK_DEG)
    mode: str = GUIDED
    last_target_s: float = 0.0         # the boot counts as a target: 3 s to get the first
    bank_rad: float | None = None      # the held target (None: none yet, fly level)
    thrust_norm: float | None = None   # None: the message did not give throttle
    speed_target_m_s: float | None = None
    loitering: bool = False
    loiter_entries: int = 0
    targets_accepted: int = 0
    targets_ignored: int = 0           # while in LOITER mode
    loiter_speed_m_s: float = 0.0      # the speed held in a loiter without a speed target

    def on_target(self, t_s: float, roll_rad: float, thrust_norm: float,
                  takes_roll: bool, takes_throttle: bool) -> bool:
        """A SET_ATTITUDE_TARGET (already decoded and range-checked) at vehicle time t_s."""
        if self.mode != GUIDED:
            self.targets_ignored += 1
            return False
        lim = self.cfg.uav.max_bank_rad
        self.bank_rad = min(max(roll_rad, -lim), lim) if takes_roll else 0.0
        self.thrust_norm = thrust_norm if takes_throttle else None
        self.last_target_s = t_s
        self.targets_accepted += 1
        return True

    def set_speed(self, speed_m_s: float) -> bool:
        u = self.cfg.uav
        if not u.min_speed_m_s <= speed_m_s <= u.max_speed_m_s:
            return False
        self.speed_target_m_s = speed_m_s
        return True

    def _hold_speed(self, speed_m_s: float, target_m_s: float | None) -> float:
        if target_m_s is None:
            return 0.0
        a_max = self.cfg.uav.max_accel_m_s2
        return min(max((target_m_s - speed_m_s) / SPEED_HOLD_TAU_S, -a_max), a_max)

    def control(self, t_s: float, speed_m_s: float) -> tuple[float, float, bool]:
        """(accel_m_s2, bank_rad, entered_or_left_loiter) for the tick starting at t_s."""
        loiter = self.mode == LOITER or t_s - self.last_target_s > self.attitude_timeout_s
        changed = loiter != self.loitering
        if changed and loiter:
            self.loiter_entries += 1
            self.loiter_speed_m_s = speed_m_s
        self.loitering = loiter
        if loiter:
            target = self.speed_target_m_s or self.loiter_speed_m_s
            return self._hold_speed(speed_m_s, target), self.loiter_bank_rad, changed
        if self.bank_rad is None:
            return 0.0, 0.0, changed                          # no target yet: level, hold
        if self.thrust_norm is None:
            return self._hold_speed(speed_m_s, self.speed_target_m_s), self.bank_rad, changed
        return self.thrust.accel(self.thrust_norm, speed_m_s), self.bank_rad, changed

    def throttle_now(self, accel_m_s2: float, speed_m_s: float) -> float:
        """The throttle the vehicle reports (VFR_HUD): the model's for the applied accel."""
        return self.thrust.throttle(accel_m_s2, speed_m_s)
