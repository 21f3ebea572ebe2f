"""Errors of the simulated world: scenario files and their values."""

from __future__ import annotations

from hil.errors import FieldError, HilError, SourceError

__all__ = ["RenderError", "ScenarioError", "SimError"]


class SimError(HilError):
    """Base class of errors raised by `hil.sim`."""


class ScenarioError(SimError, SourceError):
    """A scenario that cannot be loaded: bad TOML, unknown key, wrong type or value.

    The message is one line, ``scenario <source>: <key>: expected <expected>, found
    <found>``, for example ``scenario x.toml: [platform] speed_mps: expected a number
    in [0, 15] m/s, found 'fast'``.

    Attributes:
        source: Where the scenario came from (a file path, or the name asked for).
        key: The offending key as ``[section] key`` (``name`` for top-level keys,
            ``line N, column M`` for TOML syntax errors, empty for the whole file).
        expected: What a valid value looks like.
        found: The value found (shown with ``repr``).
        found_text: How the found value is shown, when ``repr`` is not the right way
            (``unknown key 'x'``, ``no such file``).
    """

    kind = "scenario"


class RenderError(SimError, FieldError):
    """Renderer options or inputs that cannot be rendered (``field`` names the value)."""

    prefix = "bad render input"
