"""Golden logs: recorded runs whose replay must give a known digest.

A manifest (TOML) lists them::

    [[log]]
    path = "logs/landing.mcap"      # relative to the manifest
    digest = "4118...ad"            # sha256 of the replayed output stream
    speed_mps = 1.0                 # optional: for logs without hil metadata (ROS 1)
    detector = "hsv"                # optional: the same (else the default detector)

``hil regress --golden MANIFEST`` replays each and fails when a digest moved: the
release decides differently, frame for frame, from the one that made the manifest.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from hil.report.errors import GoldenManifestError
from hil.tomlfile import parse_toml

__all__ = ["GoldenCheck", "GoldenLog", "check_golden", "format_golden", "load_manifest"]

_KEYS = {"path", "digest", "speed_mps", "detector"}


@dataclass(frozen=True, slots=True)
class GoldenLog:
    """One manifest entry."""

    path: Path
    digest: str
    speed_mps: float | None = None
    detector: str | None = None


@dataclass(frozen=True, slots=True)
class GoldenCheck:
    """The replay of one golden log."""

    log: GoldenLog
    digest: str
    divergent_frames: int

    @property
    def ok(self) -> bool:
        """The replayed digest is the expected one."""
        return self.digest == self.log.digest


def _bad(source: Path, key: str, expected: str, found: object) -> GoldenManifestError:
    text = found if isinstance(found, str) and key in ("(file)", "") else None
    return GoldenManifestError(str(source), key, expected, found, found_text=text)


def load_manifest(path: str | Path) -> list[GoldenLog]:
    """Read a golden manifest.

    Raises:
        GoldenManifestError: The file is missing, not TOML, or an entry is malformed; the
            message names the file and the key.
    """
    source = Path(path)
    try:
        text = source.read_text()
    except FileNotFoundError:
        raise _bad(source, "", "an existing golden manifest", "no such file") from None
    data = parse_toml(text, str(source), GoldenManifestError)
    entries = data.get("log")
    if not isinstance(entries, list) or not entries:
        raise _bad(source, "log", "one or more [[log]] tables", entries)
    out = []
    for i, entry in enumerate(entries):
        where = f"log[{i}]"
        unknown = set(entry) - _KEYS
        if unknown:
            key = sorted(unknown)[0]
            raise GoldenManifestError(
                str(source),
                f"{where}.{key}",
                "path, digest, speed_mps, detector",
                key,
                found_text="unknown key",
            )
        rel = entry.get("path")
        digest = entry.get("digest")
        speed = entry.get("speed_mps")
        detector = entry.get("detector")
        if not isinstance(rel, str):
            raise _bad(source, f"{where}.path", "a path relative to the manifest", rel)
        if not (isinstance(digest, str) and len(digest) == 64):
            raise _bad(source, f"{where}.digest", "64 hex characters", digest)
        if speed is not None and not (isinstance(speed, int | float) and speed > 0):
            raise _bad(source, f"{where}.speed_mps", "a number > 0", speed)
        if detector is not None and not (isinstance(detector, str) and detector):
            raise _bad(source, f"{where}.detector", "a detector spec", detector)
        out.append(
            GoldenLog(
                source.parent / rel,
                digest.lower(),
                None if speed is None else float(speed),
                detector,
            )
        )
    return out


def check_golden(manifest: str | Path) -> list[GoldenCheck]:
    """Replay every log of a manifest and compare its digest."""
    from hil.replay import replay

    checks = []
    for log in load_manifest(manifest):
        result = replay(log.path, speed_mps=log.speed_mps, detector=log.detector)
        checks.append(GoldenCheck(log, result.digest, result.divergent_frames))
    return checks


def format_golden(checks: list[GoldenCheck]) -> str:
    """One line per golden log, then the verdict."""
    lines = []
    for c in checks:
        verdict = "ok" if c.ok else f"CHANGED (now {c.digest[:16]}…)"
        lines.append(
            f"{c.log.path}: expected {c.log.digest[:16]}…, {verdict}, "
            f"{c.divergent_frames} divergent frames"
        )
    failed = [c for c in checks if not c.ok]
    lines.append(f"golden: {len(checks) - len(failed)}/{len(checks)} unchanged")
    return "\n".join(lines)
