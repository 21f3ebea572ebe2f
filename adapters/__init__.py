"""The swappable nodes of docs/architecture.md §1, run as separate processes joined over Zenoh.

Packaged as ``hil_adapters`` (a PyPI distribution called ``adapters`` exists) and
started through ``hil node NAME``:

* `hil_adapters.virtual_camera` — renders the UAV state it receives, 30 FPS;
* `hil_adapters.jetson_runner` — the 8 FPS pipeline on the newest frame;
* `hil_adapters.dji_bridge` — the virtual-stick stub that owns the simulated world.

Each module has ``main(config) -> int`` and a thin ``cli(argv)``; `hil_adapters.common`
holds the plumbing they share (Zenoh options, signals, reports).
"""

from __future__ import annotations

__all__: list[str] = []
