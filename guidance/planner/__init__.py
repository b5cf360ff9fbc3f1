"""NBO planning (paper III-C, V, VI): the cost of equation 6 and the optimisers over it."""

from guidance.config import Config
from guidance.planner.baseline import SLSQPPlanner
from guidance.planner.baselines import BASELINES
from guidance.planner.nbo import NBOPlanner, SearchSettings
from guidance.planner.problem import Belief, CostModel, Problem
from guidance.planner.result import PlanResult, shift_plan

__all__ = ["Belief", "CostModel", "NBOPlanner", "PlanResult", "Problem", "SLSQPPlanner",
           "make_planner", "shift_plan"]


def make_planner(cfg: Config, frames_per_step: int = 1, turn_factor: float = 1.0):
    """The planner that ``cfg.planner.kind`` names, on the cost model of ``cfg`` (with the
    airframe's turn factor k, ``CostModel.from_config``); ``clairvoyant`` is NBO, given the
    truth by ``guidance.mission`` (``guidance.tracker.truth``)."""
    model = CostModel.from_config(cfg, frames_per_step=frames_per_step, turn_factor=turn_factor)
    if cfg.planner.kind == "slsqp":
        return SLSQPPlanner(model)
    if cfg.planner.kind in BASELINES:
        return BASELINES[cfg.planner.kind](model)
    return NBOPlanner(model, SearchSettings(seed=cfg.planner.seed))
