"""Run logs: MCAP writing (crash-safe), schemas, reading damaged files, replay, verification and rendering.

Only `schemas` and `reader` are light; the recorder, replay and render modules import MuJoCo.
"""
