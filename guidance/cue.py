"""The cue: the initial belief of each target that the tracker starts from.

In the in-process loop the scenario generator gives it (true position plus noise, SPEC). Over
MAVLink it is a cue file: ``sim-vehicle --cue-out FILE`` writes the scenario's, an operator
writes one for a real target (YAML, or JSON which YAML reads; UTF-8, no key given twice, as
``guidance.config.read_yaml`` reads every YAML file of the project)::

    t_s: 0.0                 # seconds since vehicle boot at which the belief holds
    targets:
      - mean: [north_m, east_m, vn_m_s, ve_m_s]
        cov: [[...], [...], [...], [...]]     # 4x4, m^2, m^2/s, m^2/s^2

Without one, ``Prior.diffuse``: every target at the local origin with the scenario's spawn
radius as its position standard deviation and its initial velocity variance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from guidance.config import Config, ConfigError, read_yaml


class CueError(ValueError):
    """A cue (prior) file that cannot be used; the message names the file and the problem."""


@dataclass(frozen=True)
class Prior:
    """The initial belief: means (n, 4) [x, y, vx, vy] and covs (n, 4, 4) at boot time ``t_s``
    (seconds since the vehicle booted, the clock of time_boot_ms)."""

    means: np.ndarray
    covs: np.ndarray
    t_s: float = 0.0

    def __post_init__(self):
        m, c = np.asarray(self.means, float), np.asarray(self.covs, float)
        n = m.shape[0] if m.ndim == 2 else -1
        if m.shape != (n, 4) or c.shape != (n, 4, 4) or n < 1:
            raise CueError(f"prior: means must be (n, 4) and covs (n, 4, 4), got {m.shape}, "
                           f"{c.shape}")
        if not (np.all(np.isfinite(m)) and np.all(np.isfinite(c)) and math.isfinite(self.t_s)):
            raise CueError("prior: values must be finite")
        for i, ci in enumerate(c):
            if not np.allclose(ci, ci.T, atol=1e-9) or np.linalg.eigvalsh(ci).min() <= 0.0:
                raise CueError(f"prior: covariance of target {i} is not symmetric positive "
                               f"definite")
        if self.t_s < 0.0:
            raise CueError(f"prior: t_s must be >= 0 (seconds since boot), got {self.t_s}")

    @property
    def n_targets(self) -> int:
        return len(self.means)

    @classmethod
    def diffuse(cls, cfg: Config) -> Prior:
        """Each target at the local origin, position sd = the spawn radius, velocity 0 with the
        scenario's initial velocity variance."""
        sc = cfg.scenario
        var_p = max(sc.target_spawn_radius_m, 1.0) ** 2
        cov = np.diag([var_p, var_p, sc.init_vel_var_m2_s2, sc.init_vel_var_m2_s2])
        return cls(np.zeros((sc.n_targets, 4)), np.repeat(cov[None], sc.n_targets, axis=0))

    def to_dict(self) -> dict:
        return {"t_s": float(self.t_s),
                "targets": [{"mean": [float(x) for x in m], "cov": np.asarray(c).tolist()}
                            for m, c in zip(self.means, self.covs, strict=True)]}

    def save(self, path: str | Path) -> None:
        Path(path).write_text(
            "# guidance cue: the initial belief of each target (local NED, m and m/s) at "
            "vehicle boot time t_s\n" + yaml.safe_dump(self.to_dict(), sort_keys=False))

    @classmethod
    def from_file(cls, path: str | Path) -> Prior:
        try:
            data = read_yaml(path)          # UTF-8, no key twice: one line naming the file
        except ConfigError as e:
            raise CueError(str(e)) from None
        if not isinstance(data, dict) or set(data) - {"t_s", "targets"} \
                or not isinstance(data.get("targets"), list):
            raise CueError(f"{path}: expected a mapping with keys t_s and targets (a list of "
                           f"{{mean: [x, y, vx, vy], cov: 4x4}})")
        try:
            means = np.array([t["mean"] for t in data["targets"]], dtype=float)
            covs = np.array([t["cov"] for t in data["targets"]], dtype=float)
            return cls(means, covs, float(data.get("t_s", 0.0)))
        except (KeyError, TypeError, ValueError) as e:
            raise CueError(f"{path}: {e}") from None
