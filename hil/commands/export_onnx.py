"""Write a network policy as ONNX in the Unity ML-Agents 1.x layout.

Write POLICY (a float or int8 .npz policy file, or a registered network policy) as
FILE.onnx: inputs vector_observation[N,k] and action_masks[N,12], output
action[N,12] (per-branch log-probabilities), with a FILE.onnx.toml sidecar saying
the observation kind and the branch mapping.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.errors import UsageError

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil export-onnx``'s options."""
    parser.add_argument("policy", metavar="POLICY", help="policy file (.npz) or registered name")
    parser.add_argument("-o", "--output", required=True, metavar="FILE.onnx", help="the file")
    parser.add_argument(
        "--no-sidecar", action="store_true", help="do not write FILE.onnx.toml beside it"
    )
    parser.add_argument(
        "--force", action="store_true", help="overwrite FILE.onnx (and its sidecar)"
    )


def _check_output(output: Path, overwrite: bool, sidecar: bool) -> None:
    """Refuse outputs that `read_policy_file` would not read back, or would clobber."""
    from hil.policy.onnx_sidecar import sidecar_path

    if output.suffix != ".onnx":
        raise UsageError(f"-o {output}: expected a path ending in .onnx")
    if output.is_dir():
        raise UsageError(f"-o {output}: is a folder, expected an ONNX file path")
    if not output.parent.is_dir():
        raise UsageError(f"-o {output}: folder {output.parent} does not exist")
    if not overwrite:
        for path in (output, sidecar_path(output)) if sidecar else (output,):
            if path.exists():
                raise UsageError(f"-o {output}: {path} exists (use --force to overwrite it)")


def run(args: argparse.Namespace) -> int:
    """Run ``hil export-onnx`` (`hil.policy.onnx_export`, its sidecar `hil.policy.onnx_sidecar`).

    ``hil land --policy FILE.onnx`` then flies the file through onnxruntime.

    Args:
        args: The parsed arguments (``policy``, ``output``, ``no_sidecar``, ``force``).

    Returns:
        The exit code (0).

    Raises:
        UsageError: POLICY is not a network policy (the baseline, a ``:no-BRANCH``
            wrapper, an ONNX policy), or the output is unusable (not ``.onnx``, or
            existing without ``--force``).
        PolicyFileError: POLICY names a file that is not a usable policy.
    """
    from hil.policy.branch_words import IDENTITY
    from hil.policy.onnx_export import export_onnx, network_meanings, network_params
    from hil.policy.registry import load_policy

    output = Path(args.output)
    sidecar = not args.no_sidecar
    _check_output(output, args.force, sidecar)
    policy = load_policy(args.policy)
    params = network_params(policy)
    if params is None:
        raise UsageError(
            f"hil export-onnx: policy {args.policy!r} ({policy.name}) is not a network;"
            " expected a float or int8 policy file (.npz)"
        )
    if not sidecar and network_meanings(policy) != IDENTITY:
        raise UsageError(
            f"hil export-onnx: --no-sidecar: {args.policy} numbers its yaw and side branches"
            " otherwise than hil (a version-1 policy file); only its sidecar can say so"
        )
    export_onnx(policy, output, sidecar=sidecar, name=policy.name)
    size = output.stat().st_size
    extra = f" and {output.name}.toml" if sidecar else ""
    print(
        f"hil export-onnx: wrote {output} ({size} bytes, {params.observation} observation, "
        f"k={params.input_size}){extra}"
    )
    return 0
