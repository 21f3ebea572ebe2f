"""Python message packages for the types a ROS 1 machine lacks (hil_msgs, foxglove_msgs).

``rosbag check`` wants every type of a bag importable (``<pkg>.msg``); Debian has
no hil_msgs or foxglove_msgs. `python_messages` writes their ``.msg`` texts as
hil writes them (`hil.msgs.ros1.shipped_text`) and generates the classes with
Debian's genpy, as catkin would, into a folder to put on ``PYTHONPATH``.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from hil.msgs.ros1 import shipped_text
from tests.ros1.support import run_ros_python

#: The packages hil ships definitions of that ROS 1 Noetic does not have.
OWN_PACKAGES = ("hil_msgs", "foxglove_msgs")

_GENERATE = """
import os, sys
import genmsg.msg_loader as ml
from genpy.generator import msg_generator
src, out = sys.argv[1], sys.argv[2]
search = {p: [os.path.join('/usr/share', p, 'msg')] for p in os.listdir('/usr/share')
          if os.path.isdir(os.path.join('/usr/share', p, 'msg'))}
for p in os.listdir(src):
    search[p] = [os.path.join(src, p, 'msg')]
ctx = ml.MsgContext.create_default()
for p in sorted(os.listdir(src)):
    os.makedirs(os.path.join(out, p, 'msg'))
    open(os.path.join(out, p, '__init__.py'), 'w').close()
    names = []
    for f in sorted(os.listdir(os.path.join(src, p, 'msg'))):
        base = f[:-4]
        spec = ml.load_msg_from_file(ctx, os.path.join(src, p, 'msg', f), p + '/' + base)
        ml.load_depends(ctx, spec, search)
        with open(os.path.join(out, p, 'msg', '_' + base + '.py'), 'w') as g:
            g.write('\\n'.join(msg_generator(ctx, spec, search)))
        names.append(base)
    with open(os.path.join(out, p, 'msg', '__init__.py'), 'w') as g:
        g.write(''.join('from ._%s import *\\n' % n for n in names))
"""


def python_messages(root: Path) -> Path:
    """Generate ``hil_msgs`` and ``foxglove_msgs`` for Debian's Python under ``root``.

    Returns:
        The folder to put on ``PYTHONPATH``.
    """
    src, out = root / "msg_src", root / "msg_py"
    for package in OWN_PACKAGES:
        msgdir = src / package / "msg"
        msgdir.mkdir(parents=True)
        for path in files("hil.msgs").joinpath("definitions", package, "msg").iterdir():
            if path.name.endswith(".msg"):
                name = f"{package}/{path.name.removesuffix('.msg')}"
                (msgdir / path.name).write_text(shipped_text(name) or "", encoding="utf-8")
    done = run_ros_python(_GENERATE, str(src), str(out))
    if done.returncode != 0:
        raise RuntimeError(f"genpy failed: {done.stderr[-800:]}")
    return out
