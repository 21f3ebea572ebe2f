"""The bridge node starts without the renderer, the pipeline and OpenCV (a fast start)."""

from __future__ import annotations

import subprocess
import sys

# What the bridge's start imports: its adapter, the scenario and world, the stall watch,
# its report and the recording's state message (hil.record.uav_state_message).
_BRIDGE_START = """
import sys
import hil.nodes
hil.nodes.load_adapter("dji_bridge")
import hil.bus.command_gate, hil.record, hil.results.bridge_report
import hil.sim.scenario, hil.sim.world, hil.up.supervisor
from hil.record import uav_state_message
from hil.sim import World, load_scenario
print(sorted(m for m in ("cv2", "hil.capture", "hil.pipeline", "hil.sim.render",
                         "hil.up.run", "onnxruntime", "torch") if m in sys.modules))
"""


def test_the_bridges_start_loads_no_renderer_pipeline_or_launcher() -> None:
    done = subprocess.run(
        [sys.executable, "-c", _BRIDGE_START], capture_output=True, text=True, check=True
    )
    assert done.stdout.strip() == "[]", done.stdout


def test_the_lazy_packages_still_give_every_name() -> None:
    code = (
        "import hil.sim, hil.up\n"
        "assert all(getattr(hil.sim, n) is not None for n in hil.sim.__all__)\n"
        "assert all(getattr(hil.up, n) is not None for n in hil.up.__all__)\n"
        "try:\n    hil.sim.nothing\nexcept AttributeError as e:\n    print(e)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "module 'hil.sim' has no attribute 'nothing'"
