"""Design studies on Dask: many closed-loop runs of the ROS-free core.

    pkm sweep STUDY.yaml --out DIR [--workers N] [--scheduler ADDRESS] [--resume] [--limit N]
    pkm sweep report DIR

Modules: :mod:`.study` (study files, validation, the runs of a study), :mod:`.runner` (one run,
one task), :mod:`.store` (Parquet parts and the manifest), :mod:`.execute` (serial or Dask,
progress), :mod:`.report` (summary, figures and docs section: :mod:`.statistics`, :mod:`.figures`,
:mod:`.study_doc`), :mod:`.cli`.
Importing this package imports neither Dask nor rclpy.
"""
from .study import RunParams, Study, load_study, study_from_dict

__all__ = ["Study", "RunParams", "load_study", "study_from_dict"]
