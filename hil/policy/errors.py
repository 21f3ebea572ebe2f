"""Errors of the policy boundary: policy files (float, int8, ONNX) and their sidecars."""

from __future__ import annotations

from hil.errors import SourceError

__all__ = ["PolicyFileError"]


class PolicyFileError(SourceError):
    """A policy file that is not one, or holds the wrong shapes or metadata.

    The message is one line: ``policy file <path>: <key>: expected <...>, found <...>``.
    """

    kind = "policy file"
