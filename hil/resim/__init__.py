"""``hil resim``: re-fly a log closed loop against the platform and wind of its day.

`track` reconstructs the platform's path on the ground from the log's detections
(or a platform pose topic), `wind` estimates the wind from the logged velocity and
commands, `logdata` reads what both need from a log, and `run` writes the scenario
and flies it (docs/field-logs.md, "Re-simulation").
"""
