"""MCAP run logs (ROS 2 profile), written and read without ROS. See docs/logging.md.

Modules, each one concept (none imports from outside ``core.model`` and ``core.version``):

- :mod:`.topics`            the topics, their message types and QoS channel metadata
- :mod:`.schemas`           the ``ros2msg`` schemas of those types
- :mod:`.cdr`               CDR encoding of the messages, fast paths for the per-step ones
- :mod:`.files`             directory checks, unique file names, the write-through file
- :mod:`.run_info`          the run info a log starts with
- :mod:`.steps`             which recorded steps of a trajectory a log keeps (decimation)
- :mod:`.writer`            :class:`RunLog`, the log of one run
- :mod:`.optimization_log`  :class:`OptimizationLog`, one run log per candidate plus an index
- :mod:`.reader`            :func:`open_log` / :class:`LogFile`, reading a log back
- :mod:`.recover`           :func:`recover_log`, rebuilding a torn log
"""

from .files import LogSetupError, check_writable, log_file_path
from .optimization_log import OptimizationLog
from .reader import LogFile, LogReadError, open_log
from .recover import RecoverReport, recover_log
from .run_info import make_run_info
from .writer import RunLog

__all__ = ["LogFile", "LogReadError", "LogSetupError", "OptimizationLog", "RecoverReport", "RunLog",
           "check_writable", "log_file_path", "make_run_info", "open_log", "recover_log"]
