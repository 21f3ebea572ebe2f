"""``--detector fused``: the CNN's box, the colour mask's edge where the mask is to be trusted."""

from __future__ import annotations

import dataclasses
import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from hil.cli import main
from hil.detect import Detection, DetectorSpecError, HsvDetector, load_detector
from hil.detect.fused import FusedDetector, FusedParams
from hil.detect.registry import detector_device, detector_name
from hil.detect.scoring import iou
from hil.learn.detector_data import draw_spec, render_spec

from .held_out_frames import HELD_OUT, hsv_fooled
from .held_out_frames import box as _box

SCENARIO = Path(__file__).resolve().parents[2] / "fixtures" / "scenarios" / "fixture-hop.toml"


@pytest.fixture(scope="module")
def fused():
    return load_detector("fused")


def _whole(truth, frame):
    h, w = frame.shape[:2]
    return (
        truth is not None
        and truth[0] > 1
        and truth[1] > 1
        and truth[2] < w - 1
        and truth[3] < h - 1
    )


def _near_frames(rng, n, **changes):
    """Held-out renders of a whole target under 6 m (its side well over 48 px)."""
    out = []
    while len(out) < n:
        spec = draw_spec(rng, HELD_OUT)
        if spec.altitude_m > 6.0:
            continue
        spec = dataclasses.replace(spec, jpeg_quality=0, **changes)
        frame, truth = render_spec(spec)
        if _whole(truth, frame):
            out.append((frame, truth))
    return out


def test_it_is_registered_and_runs_where_the_cnn_runs(fused):
    assert isinstance(fused, FusedDetector)
    assert detector_name(fused) == "fused"
    assert detector_device(fused)[0] == "cpu"
    assert fused.providers == ["CPUExecutionProvider"]


def test_near_a_real_target_the_box_is_the_masks_and_the_confidence_the_cnns(fused):
    rng = np.random.default_rng(11)
    hsv = HsvDetector()
    for frame, truth in _near_frames(rng, 4, brightness=1.0):
        d = fused.detect(frame)
        cnn = fused.proposer.detect(frame)
        assert fused.last_source == "mask"
        assert d.confidence == cnn.confidence
        # The mask inside the window finds what the mask over the whole frame does.
        assert _box(d) == pytest.approx(_box(hsv.detect(frame)), abs=1.0)
        assert iou(_box(d), truth) >= 0.95
        assert iou(_box(d), truth) >= iou(_box(cnn), truth) - 0.01


def test_beside_a_red_distractor_it_keeps_to_the_helipad_where_hsv_takes_the_distractor(fused):
    frames = list(itertools.islice(hsv_fooled(5, (2.0, 12.0), tries=400), 6))
    assert len(frames) == 6
    right = 0
    for frame, truth in frames:
        d = _box(fused.detect(frame))
        right += d is not None and iou(d, truth) >= 0.5
    assert right >= 5, (right, len(frames))


def test_on_red_ground_it_falls_back_to_the_cnn_box_never_the_red_window(fused):
    rng = np.random.default_rng(3)
    hsv = HsvDetector()
    frames = _near_frames(rng, 4, ground="red-clay", brightness=1.0)
    for frame, truth in frames:
        d = fused.detect(frame)
        h = _box(hsv.detect(frame))
        # Over the whole frame the mask takes the ground.
        assert h is None or iou(h, truth) < 0.5
        assert iou(_box(d), truth) >= 0.8
        if fused.last_source == "proposer":
            assert _box(d) == _box(fused.proposer.detect(frame))


class _Fixed:
    """A proposer that always says the same box (the rules, apart from the network)."""

    def __init__(self, box):
        self.box = box

    def detect(self, frame):
        return Detection(True, *self.box, confidence=0.9)


def _square(frame, x0, y0, x1, y1, bgr=(40, 40, 200)):
    frame[y0:y1, x0:x1] = bgr
    return frame


def test_the_mask_is_taken_only_where_it_matches_the_proposed_box():
    grey = np.full((240, 320, 3), 120, np.uint8)
    # A red square 60 px: a proposal 8 px loose is tightened to it.
    frame = _square(grey.copy(), 100, 80, 160, 140)
    fused = FusedDetector(_Fixed((96.0, 76.0, 164.0, 146.0)))
    assert _box(fused.detect(frame)) == (100.0, 80.0, 160.0, 140.0)
    assert fused.last_source == "mask"
    # Red all round (red ground): the mask runs out of the window, the proposal stands.
    red = np.full((240, 320, 3), (40, 40, 200), np.uint8)
    assert _box(fused.detect(red)) == (96.0, 76.0, 164.0, 146.0)
    assert fused.last_source == "proposer"
    # A red patch a third of the proposal's size inside it: not the target's size.
    small = _square(grey.copy(), 100, 80, 120, 100)
    assert _box(fused.detect(small)) == (96.0, 76.0, 164.0, 146.0)
    # Nothing red at all: the proposal.
    assert _box(fused.detect(grey)) == (96.0, 76.0, 164.0, 146.0)
    # A proposal under min_side_px is kept as it is, the mask not looked at.
    tiny = FusedDetector(_Fixed((100.0, 80.0, 140.0, 120.0)))
    assert _box(tiny.detect(_square(grey.copy(), 102, 82, 138, 118))) == (100.0, 80.0, 140.0, 120.0)
    assert tiny.last_source == "proposer"


def test_a_target_cut_by_the_frames_edge_may_touch_the_window_there():
    grey = np.full((240, 320, 3), 120, np.uint8)
    frame = _square(grey, 0, 80, 60, 140)
    fused = FusedDetector(_Fixed((0.0, 76.0, 64.0, 144.0)))
    d = fused.detect(frame)
    assert fused.last_source == "mask"
    assert _box(d) == (0.0, 80.0, 60.0, 140.0)


def test_nothing_proposed_is_nothing_found():
    class _Nothing:
        def detect(self, frame):
            return Detection.not_found()

    fused = FusedDetector(_Nothing())
    assert not fused.detect(np.full((64, 64, 3), (40, 40, 200), np.uint8)).found
    assert fused.last_source == "none"


@pytest.mark.parametrize(
    ("field", "value"),
    [("margin", -0.1), ("min_size_ratio", 1.5), ("max_size_ratio", 0.5), ("margin_px", True),
     ("max_centre_offset", float("nan"))],
)  # fmt: skip
def test_params_out_of_range_are_one_error_naming_the_field(field, value):
    with pytest.raises(DetectorSpecError, match=f"fused {field}"):
        FusedParams(**{field: value})


def test_hil_land_without_detector_flies_the_default_fused_and_says_so(tmp_path, capsys):
    log = tmp_path / "default.mcap"
    code = main(["land", "--scenario", str(SCENARIO), "--record", str(log), "--json"])
    landed = json.loads(capsys.readouterr().out)
    assert code == 0, landed
    assert landed["detector"] == "fused"
    assert landed["inside_target"]
    # The recording names it, so replay loads it again and decides the same.
    assert main(["replay", str(log), "--json"]) == 0
    replayed = json.loads(capsys.readouterr().out)
    assert replayed["detector"] == "fused"
    assert replayed["digest"] == landed["digest"]
