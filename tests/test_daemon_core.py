"""The daemon's core without MAVLink: the schedule and the cue on their own (``run_mission`` is
the controller in lockstep with the sim's world: tests/test_mission.py)."""

from __future__ import annotations

import numpy as np
import pytest

from guidance.config import config_from_dict
from guidance.controller import GuidanceController
from guidance.cue import CueError, Prior
from guidance.tracker import Frame
from sim_vehicle.vehicle import SimWorld

pytestmark = pytest.mark.unit


def _cfg(**sections):
    base = {"scenario": {"duration_s": 60.0}, "planner": {"lambda2": 5.0},
            "sim": {"physics_dt_s": 0.02}}
    for k, v in sections.items():
        base.setdefault(k, {}).update(v)
    return config_from_dict(base)


def test_warm_up_changes_nothing():
    """The daemon and the sim warm up before the mission (compiled kernels); the first plan and
    the world's random stream are those of a cold start."""
    cfg = _cfg(scenario={"n_targets": 2})
    out = []
    for warm in (False, True):
        world = SimWorld(cfg, 3)
        ctl = GuidanceController(cfg, world.prior())
        if warm:
            ctl.warm_up(world.uav.as_array())
            world.warm_up()
        ctl.start(0.0)
        frame, _, _ = world.observe()
        assert ctl.add_frame(frame)
        plan = ctl.make_plan(0.0, world.uav.as_array())
        out.append((plan.controls, world.rng.random()))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    assert out[0][1] == out[1][1]


def test_frames_per_step_counts_the_last_step():
    cfg = _cfg(camera={"frame_period_s": 0.5})
    ctl = GuidanceController(cfg, Prior.diffuse(cfg))
    ctl.start(0.0)
    fp = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, -1.0], [-1.0, 1.0]]) * 1e4
    empty = (np.zeros((0, 2)), np.zeros((0, 2, 2)), fp)
    assert ctl.frames_per_step(0.0) == 4                 # nothing yet: T / configured period
    for k in range(9):                                   # 0, 0.5, ..., 4.0
        ctl.add_frame(Frame(0.5 * k, *empty))
    assert ctl.frames_per_step(4.0) == 4                 # (2, 4]: 2.5, 3, 3.5, 4
    assert ctl.camera_period_s() == 0.5
    assert not ctl.wait_for(4.0) and ctl.wait_for(4.5) and not ctl.wait_for(4.25)


def test_control_index_follows_the_plan_steps():
    cfg = _cfg()
    ctl = GuidanceController(cfg, Prior.diffuse(cfg))
    ctl.start(10.0)
    assert ctl.control_at(10.0) is None
    plan = ctl.make_plan(10.0, np.array([0.0, 0.0, 20.0, 0.0]))
    c = plan.controls
    assert ctl.next_plan_s == 14.0
    assert ctl.control_at(10.0) == tuple(c[0]) and ctl.control_at(11.99) == tuple(c[0])
    assert ctl.control_at(12.0) == tuple(c[1])
    assert ctl.control_at(100.0) == tuple(c[-1])         # past the horizon: the last one
    assert ctl.skip_to(13.0) == 0
    assert ctl.skip_to(23.0) == 2 and ctl.next_plan_s == 22.0


def test_restart_counts_and_resets_the_schedule():
    cfg = _cfg()
    ctl = GuidanceController(cfg, Prior.diffuse(cfg))
    ctl.start(0.0)
    ctl.make_plan(0.0, np.array([0.0, 0.0, 20.0, 0.0]))
    ctl.start(50.0, boot_zero_s=50.0)
    assert ctl.restarts == 1 and ctl.plan is None and ctl.next_plan_s == 50.0
    assert ctl.tracker.t_s == 50.0                      # the prior holds at boot time 0


def test_cue_round_trip_and_errors(tmp_path):
    cfg = _cfg(scenario={"n_targets": 2})
    prior = SimWorld(cfg, 1).prior()
    path = tmp_path / "cue.yaml"
    prior.save(path)
    back = Prior.from_file(path)
    np.testing.assert_array_equal(back.means, prior.means)
    np.testing.assert_array_equal(back.covs, prior.covs)
    bad = tmp_path / "bad.yaml"
    bad.write_text("targets: [{mean: [0, 0, 0], cov: [[1]]}]")
    with pytest.raises(CueError, match="means must be"):
        Prior.from_file(bad)
    bad.write_text("targets: [{mean: [0, 0, 0, 0], cov: [[1,0,0,0],[0,-1,0,0],[0,0,1,0],"
                   "[0,0,0,1]]}]")
    with pytest.raises(CueError, match="positive definite"):
        Prior.from_file(bad)
    with pytest.raises(CueError, match="cannot read"):
        Prior.from_file(tmp_path / "missing.yaml")
    with pytest.raises(CueError, match="n_targets"):
        GuidanceController(_cfg(), prior)


def test_diffuse_prior_is_the_spawn_disc():
    cfg = _cfg(scenario={"n_targets": 2})
    p = Prior.diffuse(cfg)
    assert p.means.shape == (2, 4) and np.all(p.means == 0.0)
    assert p.covs[0, 0, 0] == cfg.scenario.target_spawn_radius_m ** 2
