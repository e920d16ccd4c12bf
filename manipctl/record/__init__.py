"""Run logs: MCAP writing (crash-safe), schemas, reading damaged files, replay, verification and rendering.

Only `schemas` and `reader` are light; the recorder, replay and render modules import MuJoCo.
"""

from manipctl.record.reader import LogError, RunLog, read_log

__all__ = ["LogError", "RunLog", "read_log"]
