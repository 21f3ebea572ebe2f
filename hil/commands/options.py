"""The options several commands and nodes share, each declared once with one help text.

Defaults come from `hil.defaults`, the one home the registries read too. A command
or node that takes one of these calls the function here; nothing else in ``hil/`` or
``adapters/`` declares them (tests/cli/test_options.py counts the declarations).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from hil.argtypes import DOMAIN_ID, in_bound, integer_at_least, output_file
from hil.defaults import DEFAULT_DETECTOR, DEFAULT_GEOMETRY, DEFAULT_POLICY, DEVICES, GEOMETRIES
from hil.log.formats import DEFAULT_ROS_DISTRO, ROS_DISTROS, ROSBAG2_VERSIONS

__all__ = [
    "DETECTOR_HELP",
    "DEVICE_HELP",
    "GEOMETRY_HELP",
    "POLICY_HELP",
    "add_compression_argument",
    "add_detector_argument",
    "add_device_argument",
    "add_domain_id_argument",
    "add_geometry_argument",
    "add_jobs_argument",
    "add_json_argument",
    "add_latency_profile_argument",
    "add_policy_argument",
    "add_quiet_argument",
    "add_rate_argument",
    "add_ray_argument",
    "add_ros_distro_argument",
    "add_topic_map_argument",
    "add_zenoh_config_argument",
]

#: ``--detector``'s help, the same everywhere (plugins: ``pkg.mod:factory``).
DETECTOR_HELP = (
    "the detector: fused (hil's CNN proposes, the colour mask gives the edge), hsv (the "
    "colour mask), cnn (hil's own), an ONNX detector PATH.onnx "
    "with its sidecar, or a plugin pkg.mod:factory or NAME (hil plugins); default "
    f"{DEFAULT_DETECTOR}"
)
#: ``--policy``'s help, the same everywhere.
POLICY_HELP = (
    f"the controller: {DEFAULT_POLICY} (default), ppo, ppo-float, a policy file "
    "(.npz, .onnx) or a plugin pkg.mod:factory or NAME (hil plugins) [:no-BRANCH,...]"
)
#: ``--geometry``'s help.
GEOMETRY_HELP = (
    "bbox to bearing and distance: the paper's linear approximation (default) "
    "or the exact pinhole model"
)
#: ``--device``'s help.
DEVICE_HELP = "where the detector and the policy network run: auto (default), cpu or cuda"
_QUIET_HELP = "no progress on stderr (drawn only when stderr is a terminal)"
_QUIET_RUNS_HELP = "no progress on stderr (a bar on a terminal, a line per run elsewhere)"


def _help(help_text: str, when: str) -> str:
    return f"{when}: {help_text}" if when else help_text


def add_compression_argument(parser: argparse.ArgumentParser) -> None:
    """``--compression``: the chunks of a ROS 1 bag output (lz4, bz2, none)."""
    from hil.log.formats import ROS1_COMPRESSIONS

    parser.add_argument(
        "--compression",
        choices=ROS1_COMPRESSIONS,
        default=None,
        help=(
            "a ROS 1 .bag output's chunks: lz4 (default, as roslz4 writes them), bz2 or "
            "none; only a .bag output takes one"
        ),
    )


def add_detector_argument(
    parser: argparse.ArgumentParser, *, default: str | None = DEFAULT_DETECTOR, when: str = ""
) -> None:
    """``--detector SPEC``.

    Args:
        parser: The command's parser.
        default: The value when absent (None: the command picks, e.g. the log's own).
        when: A condition put before the help ("with --live").
    """
    parser.add_argument(
        "--detector", default=default, metavar="SPEC", help=_help(DETECTOR_HELP, when)
    )


def add_policy_argument(
    parser: argparse.ArgumentParser, *, default: str | None = DEFAULT_POLICY, when: str = ""
) -> None:
    """``--policy SPEC``; arguments as `add_detector_argument`'s."""
    parser.add_argument("--policy", default=default, metavar="SPEC", help=_help(POLICY_HELP, when))


def add_geometry_argument(
    parser: argparse.ArgumentParser, *, default: str | None = DEFAULT_GEOMETRY, when: str = ""
) -> None:
    """``--geometry linear|exact``; arguments as `add_detector_argument`'s."""
    parser.add_argument(
        "--geometry", choices=GEOMETRIES, default=default, help=_help(GEOMETRY_HELP, when)
    )


def add_device_argument(
    parser: argparse.ArgumentParser, *, default: str | None = None, when: str = ""
) -> None:
    """``--device auto|cpu|cuda``; None as default lets the command or node pick (auto)."""
    parser.add_argument("--device", choices=DEVICES, default=default, help=_help(DEVICE_HELP, when))


def add_json_argument(parser: argparse.ArgumentParser, *, to_file: str = "") -> None:
    """``--json``: print one JSON object, or with ``to_file`` write it to ``PATH``.

    Args:
        parser: The command's parser.
        to_file: The format written to the file (e.g. ``hil-suite v1``); empty: print.
    """
    if to_file:
        parser.add_argument(
            "--json",
            type=output_file,
            metavar="PATH",
            help=f"write the results ({to_file} JSON)",
        )
    else:
        parser.add_argument("--json", action="store_true", help="print one JSON object")


def add_latency_profile_argument(parser: argparse.ArgumentParser) -> None:
    """``--latency-profile LOG``: a recording's stage timings as the loop's process latency.

    Read by `hil.budget.latency_profile` before any run: a log without stage timings
    is one line, exit 2.
    """
    parser.add_argument(
        "--latency-profile",
        metavar="LOG",
        help=(
            "fly the stage timings of a recording (hil record, hil up --record, hil land "
            "--record) as [pipeline] process_latency_ms: each frame's end to end, drawn per "
            "frame from the run's seed"
        ),
    )


def add_quiet_argument(
    parser: argparse.ArgumentParser, *aliases: str, per_run_lines: bool = False
) -> None:
    """``--quiet``: no progress drawing.

    Args:
        parser: The command's parser.
        *aliases: Other names of the option (``--no-progress``).
        per_run_lines: The command writes a line per run where stderr is not a
            terminal (``hil suite``), which ``--quiet`` silences too.
    """
    help_text = _QUIET_RUNS_HELP if per_run_lines else _QUIET_HELP
    parser.add_argument("--quiet", *aliases, action="store_true", help=help_text)


#: ``--rate``'s bounds: a faster pace is no pace at all, and a slower one than a
#: thousandth of real time waits longer than the OS's timers hold (1e-300 overflowed).
MIN_RATE, MAX_RATE = 0.001, 1000.0


def _rate(text: str) -> float:
    """A ``--rate``: 0 (unpaced), or a finite number in [`MIN_RATE`, `MAX_RATE`]."""
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not (value == 0.0 or MIN_RATE <= value <= MAX_RATE):
        raise argparse.ArgumentTypeError(
            f"expected 0 or a number in [{MIN_RATE:g}, {MAX_RATE:g}], found {text!r}"
        )
    return value


def add_rate_argument(parser: argparse.ArgumentParser, *, unwatched: str) -> None:
    """``--rate R``: pace the run at R x real time (`hil.live.watch_rate` reads it).

    With ``--foxglove`` and no ``--rate`` a run plays at 1x real time, to be watched;
    ``--rate 0`` is as fast as it goes.

    Args:
        parser: The command's parser.
        unwatched: What the command does without ``--rate`` or ``--foxglove``.
    """
    parser.add_argument(
        "--rate",
        type=_rate,
        default=None,
        metavar="R",
        help=f"pace at R x real time, 0 as fast as it goes (default: 1 with --foxglove, "
        f"else {unwatched})",
    )


def _cpu_count() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def add_jobs_argument(parser: argparse.ArgumentParser) -> None:
    """``--jobs N``: worker processes of a suite's pool (default: the CPUs)."""
    parser.add_argument(
        "--jobs",
        type=integer_at_least(1),
        default=_cpu_count(),
        help="worker processes (default: the CPUs)",
    )


def add_ray_argument(parser: argparse.ArgumentParser) -> None:
    """``--ray auto|ADDRESS``: the runs go to a Ray cluster instead of the local pool."""
    parser.add_argument(
        "--ray", metavar="auto|ADDRESS", help="run every job on this Ray cluster (hil[ray])"
    )


def add_ros_distro_argument(parser: argparse.ArgumentParser) -> None:
    """``--ros-distro humble|jazzy``: which ROS 2's rosbag2 must read a bag folder written."""
    parser.add_argument(
        "--ros-distro",
        choices=ROS_DISTROS,
        default=DEFAULT_ROS_DISTRO,
        help=f"a ROS 2 bag output's metadata: {DEFAULT_ROS_DISTRO} (default; version "
        f"{ROSBAG2_VERSIONS[DEFAULT_ROS_DISTRO]}, read by Humble and Jazzy alike) or jazzy "
        f"(Jazzy's own version {ROSBAG2_VERSIONS['jazzy']}, which Humble cannot read)",
    )


def add_domain_id_argument(parser: argparse.ArgumentParser) -> None:
    """``--domain-id N``: the ROS domain id, the first chunk of every key (0-232)."""
    parser.add_argument(
        "--domain-id",
        type=in_bound(DOMAIN_ID),
        default=0,
        help=f"ROS domain id, {DOMAIN_ID.expected} (0)",
    )


def add_topic_map_argument(
    parser: argparse.ArgumentParser,
    *,
    use: str = "",
    file_only: bool = False,
    presets: tuple[str, ...] | None = None,
) -> None:
    """``--topic-map FILE|PRESET``: a log's camera, telemetry and commands topics.

    `hil.log.topic_map.load_topic_map` reads it.

    Args:
        parser: The command's or node's parser.
        use: What the command does with it, after the help text; with ``file_only``
            before it (the camera node's options name their source first, ``log:``).
        file_only: Only a TOML file (a `pathlib.Path`), no preset: the log camera node's.
        presets: The presets the command takes (default: all of them).
    """
    from hil.log.topic_presets import PRESETS

    if file_only:
        text = f"{use}TOML naming the log's topics (as hil replay --topic-map)"
    else:
        names = ", ".join(PRESETS if presets is None else presets)
        text = f"TOML naming the log's topics, or a preset ({names})" + (f"; {use}" if use else "")
    parser.add_argument(
        "--topic-map",
        type=Path if file_only else str,
        default=None,
        metavar="FILE.toml" if file_only else "FILE|PRESET",
        help=text,
    )


def add_zenoh_config_argument(parser: argparse.ArgumentParser) -> None:
    """``--zenoh-config FILE`` for a command or node that opens Zenoh sessions.

    Its value, or else `hil.bus.config.config_file_from_env`, is
    `hil.bus.config.ZenohConfig.file`; read it with
    ``args.zenoh_config or config_file_from_env()``.
    """
    parser.add_argument(
        "--zenoh-config",
        metavar="FILE",
        default=None,
        help="a Zenoh configuration file (JSON5; default: $ZENOH_SESSION_CONFIG_URI); hil's "
        "endpoints and settings apply where it is silent",
    )
