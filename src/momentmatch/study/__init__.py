"""The Monte Carlo study: configuration, execution, store and report; :func:`run_study` runs one."""

from .config import StudyConfig, load_config, load_preset, preset_names
from .run import StudyPlan, StudyResult, run_study

__all__ = ["StudyConfig", "StudyPlan", "StudyResult", "load_config", "load_preset", "preset_names", "run_study"]
