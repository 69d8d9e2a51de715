"""``python -m pkm_tools.experiment``: see :mod:`pkm_tools.experiment.app`."""
import sys

from .app import run_experiment

sys.exit(run_experiment())
