"""The JSON documents of ``--json``: each names its format and that format's version.

Every ``--json`` output is one object whose first keys are ``format`` (e.g.
``hil-land``) and ``format_version`` (an integer, raised when a key is removed or
changes its meaning; adding a key keeps it). The formats and their keys are
documented in one place, docs/json.md; tests/cli/test_json.py checks each against
the real output.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

__all__ = ["FORMATS", "document", "dumps"]

#: Every format a ``--json`` writes, with its current version (docs/json.md).
FORMATS: dict[str, int] = {
    "hil-land": 1,
    "hil-up": 1,
    "hil-replay": 1,
    "hil-replay-ros1": 1,
    "hil-budget": 1,
    "hil-scenarios": 1,
    "hil-info": 1,
    "hil-convert": 1,
    "hil-recover": 1,
    "hil-record": 1,
    "hil-train": 1,
    "hil-train-detector": 1,
    "hil-compress": 1,
    "hil-suite": 1,
    "hil-envelope": 1,
    "hil-resim": 1,
    "hil-plugins": 1,
    "hil-bridge-report": 1,
}


def document(fmt: str, body: Mapping[str, Any]) -> dict[str, Any]:
    """``body`` under the envelope keys of format ``fmt``.

    Args:
        fmt: A key of `FORMATS`.
        body: The document's own keys; none may be ``format`` or ``format_version``.

    Returns:
        ``{"format": fmt, "format_version": FORMATS[fmt], **body}``.

    Raises:
        KeyError: ``fmt`` is not a known format.
        ValueError: ``body`` has an envelope key of its own (a programming error).
    """
    version = FORMATS[fmt]
    clash = {"format", "format_version"} & set(body)
    if clash:
        raise ValueError(f"{fmt}: the body has the envelope's keys {sorted(clash)}")
    return {"format": fmt, "format_version": version, **body}


def dumps(fmt: str, body: Mapping[str, Any], **kwargs: Any) -> str:
    """One JSON line of format ``fmt`` (keys sorted, as every ``--json`` prints).

    Args:
        fmt: A key of `FORMATS`.
        body: The document's own keys.
        **kwargs: Passed to `json.dumps` (e.g. ``allow_nan=False``).

    Returns:
        The JSON text.
    """
    return json.dumps(document(fmt, body), sort_keys=True, **kwargs)
