"""What a replay runs with: camera profile, controller constants, policy, detector.

Each comes from the replay's options, else the recording's metadata, else the
defaults; each fallback is noted in the result's ``notes``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from hil.core.camera import PROFILES, profile_by_name
from hil.core.command import ActionMapping
from hil.core.controller import ControllerParams
from hil.detect.registry import DEFAULT_DETECTOR
from hil.log.topic_map import TopicMap
from hil.policy.protocol import Policy
from hil.policy.registry import load_policy
from hil.replay.result import ReplayError

__all__ = ["SPEED_DEFAULTED", "recorded_detector", "replay_settings"]

#: Starts the note of a replay whose speed is the default (none recorded, none given):
#: the summary names it as the likely cause of divergence (`hil.commands.replay`).
SPEED_DEFAULTED = "speed: none recorded"


def replay_settings(
    log_path: str | Path,
    tmap: TopicMap,
    meta: dict[str, str],
    speed_mps: float | None,
    geometry: str | None,
    policy: Policy | None,
    notes: list[str],
) -> tuple[Any, ControllerParams, Policy]:
    """Camera profile, controller constants and policy for a replay.

    Args:
        log_path: The log (for the error message).
        tmap: Its topic map (which may name the camera profile).
        meta: The recording's ``hil`` metadata.
        speed_mps: ``--speed``, or None for the recording's.
        geometry: ``--geometry``, or None for the recording's.
        policy: The policy given, or None for the recording's.
        notes: Each fallback to a default is appended here.

    Returns:
        The camera profile, the controller's constants and the policy.

    Raises:
        ReplayError: The metadata names an unknown profile, a bad speed or geometry.
    """

    def bad(key: str, value: str, expected: str) -> ReplayError:
        return ReplayError(f"{log_path}: metadata hil.{key}={value!r}, expected {expected}")

    name = tmap.camera_profile or meta.get("camera_profile")
    if name is None:
        name = tmap.profile
        notes.append(f"camera profile: none recorded, using {name}")
    elif name not in PROFILES:
        raise bad("camera_profile", name, "one of " + ", ".join(sorted(PROFILES)))
    if speed_mps is None:
        text = meta.get("speed_mps")
        if text is None:
            speed_mps = ActionMapping().horizontal_mps
            notes.append(f"{SPEED_DEFAULTED}, using the paper's {speed_mps} m/s (--speed)")
        else:
            try:
                speed_mps = float(text)
            except ValueError:
                speed_mps = math.nan
            if not (math.isfinite(speed_mps) and speed_mps > 0):
                raise bad("speed_mps", text, "a speed > 0 in m/s")
    chosen = geometry or meta.get("geometry", "linear")
    if chosen not in ("linear", "exact"):
        raise bad("geometry", chosen, "linear or exact")
    if policy is None:
        spec = meta.get("policy", "baseline")
        policy = load_policy(spec)
    params = ControllerParams(mapping=ActionMapping(speed_mps), geometry=chosen)
    return profile_by_name(name), params, policy


def recorded_detector(metadata: dict[str, dict[str, str]], notes: list[str]) -> str:
    """The detector a recording names: ``hil`` (in process), else ``hil_detector`` (hil up).

    Args:
        metadata: The log's metadata records.
        notes: The fallback to the default detector is appended here.

    Returns:
        The detector's spec.
    """
    spec = metadata.get("hil", {}).get("detector") or metadata.get("hil_detector", {}).get(
        "detector"
    )
    if spec:
        return spec
    notes.append(f"detector: none recorded, using {DEFAULT_DETECTOR} (--detector)")
    return DEFAULT_DETECTOR
