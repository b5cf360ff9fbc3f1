"""Monte Carlo experiments (paper VII): sweeps of configurations, run on local processes or a
Dask cluster, stored in SQLite one row per (configuration, seed), rendered as the paper's
Tables II/III and Figures 1-4.

``sweep`` expands a sweep file; ``runner`` runs the missing rows; ``store`` is the database;
``stats`` the intervals; ``report`` and ``figures`` the rendered results; ``cli`` the shell.
"""

from guidance.experiment.runner import run_one, run_sweep
from guidance.experiment.store import Store
from guidance.experiment.sweep import (
                                       ExperimentError,
                                       Sweep,
                                       SweepConfig,
                                       config_hash,
                                       load_sweep,
                                       sweep_from_dict,
)

__all__ = ["ExperimentError", "Store", "Sweep", "SweepConfig", "config_hash", "load_sweep",
           "run_one", "run_sweep", "sweep_from_dict"]
