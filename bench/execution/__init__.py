"""One run folder and one executor for `bench run`, `bench dataset` and `bench assets`."""

from bench.execution.executor import BACKEND_NAMES, ExecConfig, ExecStats, execute, progress_bar
from bench.execution.folder import RunFolder, with_defaults
from bench.execution.job import Job, Task, UnitResult

__all__ = ["BACKEND_NAMES", "ExecConfig", "ExecStats", "Job", "RunFolder", "Task", "UnitResult", "execute",
           "progress_bar", "with_defaults"]
