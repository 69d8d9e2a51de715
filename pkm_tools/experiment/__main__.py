"""``python -m pkm_sim.experiment``: see :mod:`pkm_sim.experiment.app`."""
import sys

from .app import run_experiment

sys.exit(run_experiment())
