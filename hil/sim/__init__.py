"""The simulated world: DJI UAV, gimbal, moving platform, wind, renderer, scenarios."""
