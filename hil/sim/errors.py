"""Errors of the simulated world: scenario files and their values."""

from __future__ import annotations

from hil.errors import FieldError, HilError

__all__ = ["RenderError", "ScenarioError", "SimError"]


class SimError(HilError):
    """Base class of errors raised by `hil.sim`."""


class ScenarioError(SimError):
    """A scenario that cannot be loaded: bad TOML, unknown key, wrong type or value.

    The message is one line, ``scenario <source>: <key>: expected <expected>, found
    <found>``, for example ``scenario x.toml: [platform] speed_mps: expected a number
    >= 0, found 'fast'``.

    Attributes:
        source: Where the scenario came from (a file path, or the name asked for).
        key: The offending key as ``[section] key`` (``name`` for top-level keys,
            ``line N, column M`` for TOML syntax errors, empty for the whole file).
        expected: What a valid value looks like.
        found: The value found (shown with ``repr``).
        found_text: How the found value is shown, when ``repr`` is not the right way
            (``unknown key 'x'``, ``no such file``).
    """

    def __init__(
        self,
        source: str,
        key: str,
        expected: str,
        found: object,
        *,
        found_text: str | None = None,
    ) -> None:
        self.source = source
        self.key = key
        self.expected = expected
        self.found = found
        self.found_text = found_text if found_text is not None else repr(found)
        where = f"scenario {source}: {key}" if key else f"scenario {source}"
        # repr() escapes newlines; found_text is ours, so the message stays one line.
        super().__init__(f"{where}: expected {expected}, found {self.found_text}")


class RenderError(SimError, FieldError):
    """Renderer options or inputs that cannot be rendered (``field`` names the value)."""

    prefix = "bad render input"
