"""The pure core: camera model, geometry, observations, controller, command mapping.

Nothing here does I/O, reads a clock, keeps global state or draws unseeded random
numbers (DESIGN §2, §4).
"""
