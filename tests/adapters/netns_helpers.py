"""Network namespaces as hosts for the adapters: a small lab of veth links and a switch.

`Lab.create` makes four network namespaces, named after this process's id and a
random tag so that parallel runs never share one::

    hil-<pid>-<tag>-hub      Linux bridge br0, 10.77.0.254/24 (the watcher's host)
      ├─ veth h-bridge ── eth0 in hil-<pid>-<tag>-bridge   10.77.0.1/24  dji-bridge
      ├─ veth h-camera ── eth0 in hil-<pid>-<tag>-camera   10.77.0.2/24  virtual-camera
      └─ veth h-runner ── eth0 in hil-<pid>-<tag>-runner   10.77.0.3/24  jetson-runner

Every interface is created inside its namespace (``ip -n NS link add ... peer ...
netns OTHER``), so nothing appears, even for a moment, in the host's own namespace,
and the subnet can be the same in every run: the namespaces see nothing but each
other. ``lo`` is brought up in each, and every program started on a host gets a
/dev/shm of its own (`PRIVATE_SHM`), so that Zenoh cannot pass samples through
shared memory behind the links' back. `Lab.destroy` kills whatever still runs in the
namespaces and deletes them (the veths and the bridge go with them).

`node_command` builds a ``hil node`` command line the way ``hil up`` does
(`hil.up.run_up`): listen on the host's veth address, connect to the other nodes and
to the watcher, the bridge with ``--wait-for``. `watch_command` runs this file as a
script in the hub: a Zenoh peer that waits for the bridge's touchdown report
(``/hil/touchdown``) and writes it to a file, since the test process itself cannot
join the namespaces' network.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import secrets
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

#: The private subnet inside the lab (the namespaces reach nothing else).
SUBNET_PREFIX = "10.77.0"
#: Zenoh port every node listens on: each is alone on its host, as on real hosts.
PORT = 7447
#: Lab host -> the last octet of its address.
HOSTS: dict[str, int] = {"hub": 254, "bridge": 1, "camera": 2, "runner": 3}
#: ``hil node`` name -> ROS 2 node name (liveliness) and lab host.
NODE_HOSTS: dict[str, tuple[str, str]] = {
    "dji-bridge": ("dji_bridge", "bridge"),
    "virtual-camera": ("virtual_camera", "camera"),
    "jetson-runner": ("jetson_runner", "runner"),
}
#: The watcher's ROS 2 node name.
WATCHER_NODE = "netns_watch"
#: Runs a program with a /dev/shm of its own (a private mount namespace and tmpfs),
#: as on a separate host. Zenoh 1.x enables shared-memory transport by default
#: (``transport/shared_memory``, samples over 3 kB) and peers on one machine use it
#: whatever the network namespaces: the frames would never cross the veth links.
#: The nodes' Zenoh config has no switch for it, so each host gets its own /dev/shm,
#: and the peers, unable to open each other's segments, fall back to the link.
PRIVATE_SHM: tuple[str, ...] = (
    "unshare",
    "--mount",
    "--propagation",
    "private",
    "sh",
    "-c",
    'mount -t tmpfs -o size=64m,mode=1777 hil-shm /dev/shm && exec "$0" "$@"',
)


class LabError(RuntimeError):
    """An ``ip`` command failed: the message names the command and its stderr."""


def _ip(*args: str) -> str:
    """Run ``ip ARGS``; return its stdout, raise `LabError` naming it on failure."""
    proc = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30, check=False)
    if proc.returncode != 0:
        detail = (proc.stderr or proc.stdout).strip().splitlines()
        raise LabError(f"`ip {' '.join(args)}` failed: {detail[-1] if detail else proc.returncode}")
    return proc.stdout


def netns_unavailable() -> str | None:
    """Why network namespaces cannot be made here, found by trying; None when they can.

    Tries, in a throw-away namespace, what `Lab.create` and `Lab.start` need:
    ``ip netns add``, a veth pair, a Linux bridge and a private /dev/shm
    (`PRIVATE_SHM`).

    Returns:
        A reason to skip, or None.
    """
    if os.geteuid() != 0:
        return f"network namespaces need root (CAP_SYS_ADMIN, CAP_NET_ADMIN); uid is {os.geteuid()}"
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2) on PATH"
    probe = f"hil-{os.getpid()}-{secrets.token_hex(3)}-probe"
    try:
        _ip("netns", "add", probe)
    except LabError as exc:
        return f"cannot make a network namespace: {exc}"
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"cannot run `ip netns add`: {exc}"
    try:
        _ip("-n", probe, "link", "add", "pa", "type", "veth", "peer", "name", "pb")
        _ip("-n", probe, "link", "add", "pbr", "type", "bridge")
        shm = subprocess.run(
            ["ip", "netns", "exec", probe, *PRIVATE_SHM, "true"],
            capture_output=True,
            text=True,
            timeout=30,
            check=False,
        )
        if shm.returncode != 0:
            lines = (shm.stderr or shm.stdout).strip().splitlines()
            return (
                "cannot give a namespace its own /dev/shm (unshare --mount, mount -t tmpfs): "
                f"{lines[-1] if lines else shm.returncode}"
            )
    except LabError as exc:
        return f"cannot make veth links or a bridge in a namespace: {exc}"
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"cannot run a program in a namespace: {exc}"
    finally:
        with contextlib.suppress(LabError, OSError, subprocess.TimeoutExpired):
            _ip("netns", "del", probe)
    return None


@dataclass
class Lab:
    """Four namespaces joined by a bridge; see the module docstring.

    Attributes:
        prefix: Namespace names start with it (``hil-<pid>-<tag>``).
        namespaces: Host name -> namespace name, as created so far.
        procs: Processes started in the lab (`start`), stopped by `destroy`.
    """

    prefix: str
    namespaces: dict[str, str] = field(default_factory=dict)
    procs: list[subprocess.Popen[bytes]] = field(default_factory=list)

    @classmethod
    def create(cls, prefix: str | None = None) -> Lab:
        """Make the namespaces, the veth links, the bridge and the addresses.

        Args:
            prefix: Namespace name prefix (default ``hil-<pid>-<random tag>``).

        Returns:
            The lab; on failure whatever was made is deleted again.

        Raises:
            LabError: An ``ip`` command failed.
        """
        lab = cls(prefix or f"hil-{os.getpid()}-{secrets.token_hex(3)}")
        try:
            for host in HOSTS:
                name = f"{lab.prefix}-{host}"
                _ip("netns", "add", name)
                lab.namespaces[host] = name
                _ip("-n", name, "link", "set", "lo", "up")
            hub = lab.namespaces["hub"]
            _ip("-n", hub, "link", "add", "br0", "type", "bridge")
            for host, octet in HOSTS.items():
                if host == "hub":
                    continue
                ns = lab.namespaces[host]
                port = f"h-{host}"
                _ip(
                    "-n",
                    hub,
                    "link",
                    "add",
                    port,
                    "type",
                    "veth",
                    "peer",
                    "name",
                    "eth0",
                    "netns",
                    ns,
                )
                _ip("-n", hub, "link", "set", port, "master", "br0")
                _ip("-n", hub, "link", "set", port, "up")
                _ip("-n", ns, "addr", "add", f"{SUBNET_PREFIX}.{octet}/24", "dev", "eth0")
                _ip("-n", ns, "link", "set", "eth0", "up")
            _ip("-n", hub, "addr", "add", f"{SUBNET_PREFIX}.{HOSTS['hub']}/24", "dev", "br0")
            _ip("-n", hub, "link", "set", "br0", "up")
        except BaseException:
            lab.destroy()
            raise
        return lab

    def address(self, host: str) -> str:
        """The IPv4 address of ``host`` inside the lab."""
        return f"{SUBNET_PREFIX}.{HOSTS[host]}"

    def endpoint(self, host: str, port: int = PORT) -> str:
        """The Zenoh TCP endpoint of ``host``: ``tcp/10.77.0.N:PORT``."""
        return f"tcp/{self.address(host)}:{port}"

    def exec_prefix(self, host: str) -> list[str]:
        """The command prefix that runs a program on ``host``: its namespace, its own /dev/shm.

        See `PRIVATE_SHM`: without it Zenoh would pass every sample over 3 kB through
        shared memory, not over the links.
        """
        return ["ip", "netns", "exec", self.namespaces[host], *PRIVATE_SHM]

    def start(self, host: str, argv: Sequence[str], stderr: Path) -> subprocess.Popen[bytes]:
        """Start ``argv`` in ``host``'s namespace, in its own session, stderr to a file.

        ``ip netns exec``, ``unshare`` and ``sh`` each exec the next, so the process
        (and its group) is the program itself.
        """
        with stderr.open("ab") as err:
            proc = subprocess.Popen(
                [*self.exec_prefix(host), *argv],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=err,
                start_new_session=True,
            )
        self.procs.append(proc)
        return proc

    def link_bytes(self, host: str) -> tuple[int, int]:
        """Bytes received and sent on ``host``'s ``eth0`` (its veth end)."""
        out = _ip("-n", self.namespaces[host], "-j", "-s", "link", "show", "eth0")
        stats = json.loads(out)[0]["stats64"]
        return int(stats["rx"]["bytes"]), int(stats["tx"]["bytes"])

    def pids(self, host: str) -> list[int]:
        """Process ids running in ``host``'s namespace."""
        return [int(p) for p in _ip("netns", "pids", self.namespaces[host]).split()]

    def stop(self, grace_s: float = 10.0) -> None:
        """SIGTERM every started process group, SIGKILL what is left after ``grace_s``."""
        for proc in self.procs:
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        for proc in self.procs:
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(max(0.0, deadline - time.monotonic()))
        for proc in self.procs:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()

    def destroy(self) -> None:
        """Stop the processes, kill anything else in the namespaces, delete them.

        Safe to call twice and after a partial `create`; it tries every namespace even
        when one fails and raises the first failure at the end.
        """
        self.stop(grace_s=2.0)
        failure: LabError | None = None
        for host, name in list(self.namespaces.items()):
            with contextlib.suppress(LabError):
                for pid in self.pids(host):
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(pid, signal.SIGKILL)
            try:
                _ip("netns", "del", name)
            except LabError as exc:
                failure = failure or exc
                continue
            del self.namespaces[host]
        if failure is not None:
            raise failure


def existing_namespaces() -> set[str]:
    """Names of the network namespaces ``ip netns`` knows."""
    return {line.split()[0] for line in _ip("netns", "list").splitlines() if line.strip()}


def node_command(
    lab: Lab,
    node: str,
    *,
    scenario: str,
    seed: int,
    report: Path,
    python: str = sys.executable,
    extra: Sequence[str] = (),
) -> list[str]:
    """The ``hil node NODE`` command for ``node``'s lab host, as ``hil up`` builds it.

    Listens on the host's veth address, connects to the other two nodes and the
    watcher in the hub; the bridge waits for the camera, the runner and the watcher.
    """
    _, host = NODE_HOSTS[node]
    cmd = [python, "-m", "hil.cli", "node", node, "--scenario", scenario, "--seed", str(seed)]
    cmd += ["--report", str(report), "--listen", lab.endpoint(host)]
    for other, (_, other_host) in NODE_HOSTS.items():
        if other != node:
            cmd += ["--connect", lab.endpoint(other_host)]
    cmd += ["--connect", lab.endpoint("hub")]
    if node == "dji-bridge":
        cmd += ["--wait-for", f"virtual_camera,jetson_runner,{WATCHER_NODE}"]
    return [*cmd, *extra]


def watch_command(lab: Lab, out: Path, timeout_s: float, python: str = sys.executable) -> list[str]:
    """The watcher's command (this file as a script), to run in the hub."""
    cmd = [python, str(Path(__file__).resolve()), "--out", str(out), "--timeout", repr(timeout_s)]
    cmd += ["--listen", lab.endpoint("hub")]
    for _, host in NODE_HOSTS.values():
        cmd += ["--connect", lab.endpoint(host)]
    return cmd


def _watch(argv: Sequence[str] | None = None) -> int:
    """Wait for one touchdown report and write it (JSON) to ``--out``; 1 on timeout."""
    import threading

    from hil.bus import ZenohConfig, ZenohTransport
    from hil.msgs import decode

    parser = argparse.ArgumentParser(description=_watch.__doc__)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--timeout", type=float, required=True)
    parser.add_argument("--listen", action="append", default=[])
    parser.add_argument("--connect", action="append", default=[])
    args = parser.parse_args(argv)
    got: list[str] = []
    done = threading.Event()

    def on_touchdown(sample: object) -> None:
        got.append(str(decode(sample.data, "std_msgs/msg/String").data))  # type: ignore[attr-defined]
        done.set()

    config = ZenohConfig.from_options(listen=args.listen, connect=args.connect)
    with ZenohTransport(config, node=WATCHER_NODE) as bus:
        bus.subscribe("/hil/touchdown", "std_msgs/msg/String", on_touchdown)
        if not done.wait(args.timeout):
            print(f"netns watch: no touchdown report in {args.timeout:g} s", file=sys.stderr)
            return 1
    tmp = args.out.with_name(args.out.name + ".tmp")
    tmp.write_text(got[0] + "\n", encoding="utf-8")
    os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(_watch())
