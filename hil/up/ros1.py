"""``hil up --ros1``: the ROS 1 master and the ``dji_sdk`` bridge beside the run's nodes.

The bridge (``hil node ros1-bridge``, `hil_adapters.ros1_bridge`) runs under
Debian's Python, where rospy lives, with this interpreter's site-packages
appended (zenoh, numpy: same CPython 3.11 ABI; docs/decisions.md). It joins the
run as the external runner from the join file. ``ROS_MASTER_URI``, when it names a
master that answers, is joined; otherwise the bridge starts ``roscore`` on that
port (default 11311) and stops it at the end. In lockstep the bridge is the
runner's part of the clock (`hil_adapters.ros1_lockstep`).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import sysconfig
from pathlib import Path
from urllib.parse import urlparse

from hil.errors import UsageError
from hil.node_specs import node_spec
from hil.up.errors import UpError
from hil.up.supervisor import Child

__all__ = [
    "ROS_PYTHON",
    "check_ros1",
    "generate_types",
    "master_answers",
    "master_uri",
    "ros1_env",
    "ros1_line",
    "ros_python",
    "start_bridge",
]

#: Debian's interpreter, where rospy and the message packages are (``HIL_ROS1_PYTHON``).
ROS_PYTHON = os.environ.get("HIL_ROS1_PYTHON", "/usr/bin/python3")
_DEFAULT_URI = "http://127.0.0.1:11311"
# Appends our site-packages after Debian's own, then runs the node as hil up does.
_BOOT = (
    "import site, sys; site.addsitedir(sys.argv.pop(1)); from hil.nodes import main; "
    "sys.exit(main(sys.argv[1:]))"
)
# The same for a module's ``cli``, after importing Debian's modules named first (rosbag:
# its Cryptodome takes Debian's cffi backend, which the venv's cffi 2 would mismatch).
_BOOT_MODULE = (
    "import importlib, site, sys; [importlib.import_module(m) for m in sys.argv.pop(1).split()]; "
    "site.addsitedir(sys.argv.pop(1)); "
    "sys.exit(importlib.import_module(sys.argv.pop(1)).cli(sys.argv[1:]))"
)
_GENERATE = (
    "import site, sys; site.addsitedir(sys.argv.pop(1)); from pathlib import Path; "
    "from hil_adapters.ros1_types import generate; generate(Path(sys.argv[1]))"
)


def check_ros1(prog: str = "hil up") -> None:
    """Refuse ``--ros1`` where ROS 1 cannot run (one line, before any node starts)."""
    import shutil

    if not Path(ROS_PYTHON).exists():
        raise UsageError(f"{prog}: --ros1: no {ROS_PYTHON} (set HIL_ROS1_PYTHON; make ros1)")
    done = subprocess.run(
        [ROS_PYTHON, "-c", "import rospy, genpy, genmsg, sensor_msgs.msg"],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["?"])[-1]
        raise UsageError(f"{prog}: --ros1: {ROS_PYTHON} cannot import rospy: {last} (make ros1)")
    if not master_answers(master_uri()) and shutil.which("roscore") is None:
        raise UsageError(f"{prog}: --ros1: no ROS master answers and no roscore (make ros1)")


def master_uri() -> str:
    """The ROS master to join or start."""
    return os.environ.get("ROS_MASTER_URI") or _DEFAULT_URI


def master_answers(uri: str) -> bool:
    """Whether something listens at the master's host and port."""
    url = urlparse(uri)
    try:
        with socket.create_connection((url.hostname or "127.0.0.1", url.port or 11311), 0.5):
            return True
    except OSError:
        return False


def ros1_env(work_dir: Path) -> dict[str, str]:
    """The environment of a process under Debian's Python on the run's master."""
    env = dict(os.environ, ROS_MASTER_URI=master_uri(), ROS_HOME=str(work_dir / "ros"))
    env.setdefault("ROS_IP", "127.0.0.1")
    env.pop("VIRTUAL_ENV", None)
    return env


def generate_types(types_dir: Path, env: dict[str, str], prog: str = "hil up") -> None:
    """Generate the ``dji_sdk`` classes under ``types_dir`` (`hil_adapters.ros1_types`)."""
    site = sysconfig.get_paths()["purelib"]
    made = subprocess.run(
        [ROS_PYTHON, "-P", "-c", _GENERATE, site, str(types_dir)],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if made.returncode != 0:
        last = (made.stderr.strip().splitlines() or ["?"])[-1]
        raise UpError(f"{prog}: --ros1: the dji_sdk classes were not generated: {last}")


def ros_python(module: str, *args: str, first: tuple[str, ...] = ()) -> list[str]:
    """The command that runs ``module``'s ``cli(argv)`` under Debian's Python.

    Args:
        module: The module whose ``cli`` runs.
        *args: Its arguments.
        first: Debian's modules to import before this interpreter's site-packages
            are appended (they then bind Debian's own dependencies).
    """
    site = sysconfig.get_paths()["purelib"]
    return [ROS_PYTHON, "-P", "-c", _BOOT_MODULE, " ".join(first), site, module, *args]


def ros1_line(prog: str, types_dir: Path) -> str:
    """The line that tells the user how to start a ROS controller on this run's master."""
    return f"{prog}: --ros1: ROS_MASTER_URI={master_uri()} PYTHONPATH={types_dir}"


def start_bridge(work_dir: Path, join: Path, launcher_pid: int, lockstep: bool = False) -> Child:
    """Start ``hil node ros1-bridge`` on the run's join file (roscore with it if needed).

    With ``lockstep`` it takes the runner's part of the lockstep clock
    (`hil_adapters.ros1_lockstep`).
    """
    spec = node_spec("ros1_bridge")
    uri = master_uri()
    env = ros1_env(work_dir)
    report = work_dir / f"{spec.name}.json"
    site = sysconfig.get_paths()["purelib"]
    types_dir = work_dir / "ros1_py"
    # The controller imports these too: made before the line that names them.
    generate_types(types_dir, env)
    print(ros1_line("hil up", types_dir), file=sys.stderr)
    cmd = [ROS_PYTHON, "-P", "-c", _BOOT, site, str(spec.adapter), str(spec.cli_name)]
    cmd += ["--join", str(join), "--report", str(report), "--exit-with", str(launcher_pid)]
    cmd += ["--types-dir", str(types_dir), *(["--lockstep"] if lockstep else [])]
    if not master_answers(uri):
        cmd.append("--start-master")
    stderr_path = work_dir / f"{spec.name}.stderr"
    with stderr_path.open("wb") as err:
        proc = subprocess.Popen(
            cmd,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=err,
            start_new_session=True,
        )
    return Child(spec.name, proc, stderr_path, report)
