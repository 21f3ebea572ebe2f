"""Policies: anything that maps the paper's observation to the four discrete branches."""

from __future__ import annotations

from hil.policy.baseline import BaselineParams, BaselinePolicy
from hil.policy.protocol import Policy

__all__ = ["BaselineParams", "BaselinePolicy", "Policy"]
