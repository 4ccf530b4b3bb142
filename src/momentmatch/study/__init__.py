"""The Monte Carlo study: configuration, execution, store and report; :func:`run_study` runs one."""

from .cluster import SlurmSettings
from .config import StudyConfig, load_config, load_preset, preset_names
from .records import TaskRecord
from .run import SessionStats, StudyPlan, StudyResult, run_study
from .runner import TaskResult
from .store import StudyMismatchError
from .summary import FitSummary

__all__ = ["FitSummary", "SessionStats", "SlurmSettings", "StudyConfig", "StudyMismatchError", "StudyPlan", "StudyResult", "TaskRecord",
           "TaskResult", "load_config", "load_preset", "preset_names", "run_study"]
