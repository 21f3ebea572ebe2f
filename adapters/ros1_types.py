"""The ``dji_sdk`` message and service classes for Debian's rospy, generated from hil's texts.

ROS 1 Noetic on Debian has no ``dji_sdk`` package. hil ships the wrapper's own
definitions (``hil/msgs/dji_sdk``: ``Gimbal.msg``, ``SDKControlAuthority.srv``,
``DroneTaskControl.srv``, ``SetLocalPosRef.srv``, copied from the DJI Onboard SDK
ROS wrapper) and `generate` turns them into a Python package with Debian's genmsg
and genpy, as catkin would: the same MD5 sums as the wrapper's, so ``rosservice
call`` and a controller built against the real wrapper talk to hil's bridge
unchanged. Put the folder it returns on ``PYTHONPATH`` (``from dji_sdk.srv import
SDKControlAuthority``).

Runs under Debian's ``/usr/bin/python3`` (genmsg, genpy); ``python3 -m
hil_adapters.ros1_types DIR`` writes the package under ``DIR`` and prints ``DIR``.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path
from typing import Any

__all__ = ["PACKAGE", "definitions", "generate"]

#: The ROS 1 package name of the wrapper's messages and services.
PACKAGE = "dji_sdk"
_SHARE = "/usr/share"  # Debian's message packages: /usr/share/<pkg>/msg


def definitions() -> dict[str, str]:
    """``msg/Name`` or ``srv/Name`` -> the wrapper's definition text, as hil ships it."""
    # By path: importing hil.msgs would want numpy, which Debian's Python lacks.
    spec = importlib.util.find_spec("hil")
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError("the hil package is not importable")
    root = Path(next(iter(spec.submodule_search_locations))) / "msgs" / PACKAGE
    out: dict[str, str] = {}
    for kind in ("msg", "srv"):
        for path in sorted(root.joinpath(kind).iterdir(), key=lambda p: p.name):
            if path.name.endswith("." + kind):
                out[f"{kind}/{path.name[: -len(kind) - 1]}"] = path.read_text(encoding="utf-8")
    return out


def _search_path(src: Path) -> dict[str, list[str]]:
    """Each message package genmsg may resolve a field type in: Debian's, and ours."""
    search = {
        p: [os.path.join(_SHARE, p, "msg")]
        for p in os.listdir(_SHARE)
        if os.path.isdir(os.path.join(_SHARE, p, "msg"))
    }
    search[PACKAGE] = [str(src / "msg")]
    return search


def generate(out: Path) -> Path:
    """Write the ``dji_sdk`` Python package (``msg`` and ``srv``) under ``out``.

    Args:
        out: The folder to put on ``PYTHONPATH``; created if missing.

    Returns:
        ``out``.
    """
    import genmsg.msg_loader as ml
    from genpy.generator import msg_generator, srv_generator

    src = out / "_src"
    for name, text in definitions().items():
        (src / name).parent.mkdir(parents=True, exist_ok=True)
        (src / (name + "." + name.split("/")[0])).write_text(text, encoding="utf-8")
    search = _search_path(src)
    ctx = ml.MsgContext.create_default()
    pkg = out / PACKAGE
    made: dict[str, list[str]] = {"msg": [], "srv": []}
    for name in definitions():
        kind, base = name.split("/")
        (pkg / kind).mkdir(parents=True, exist_ok=True)
        path = str(src / kind / f"{base}.{kind}")
        spec: Any
        if kind == "msg":
            spec = ml.load_msg_from_file(ctx, path, f"{PACKAGE}/{base}")
            ml.load_depends(ctx, spec, search)
            code = msg_generator(ctx, spec, search)
        else:
            spec = ml.load_srv_from_file(ctx, path, f"{PACKAGE}/{base}")
            ml.load_depends(ctx, spec, search)
            code = srv_generator(ctx, spec, search)
        (pkg / kind / f"_{base}.py").write_text("\n".join(code), encoding="utf-8")
        made[kind].append(base)
    (pkg / "__init__.py").write_text("", encoding="utf-8")
    for kind, names in made.items():
        lines = "".join(f"from ._{n} import *\n" for n in names)
        (pkg / kind / "__init__.py").write_text(lines, encoding="utf-8")
    return out


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python3 -m hil_adapters.ros1_types DIR")
    print(generate(Path(sys.argv[1])))
