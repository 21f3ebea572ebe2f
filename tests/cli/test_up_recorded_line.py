"""``hil up --record``'s summary line says what the recording lost, as lost."""

from __future__ import annotations

from hil.commands.up import _recorded


def test_the_recorded_line_counts_the_frames_the_recording_lost() -> None:
    line = _recorded(
        {"messages": 2774, "lost": 1, "frames_lost": 140, "missed_at_end": {"/uav/state": 2}}
    )
    assert line.startswith("2774 messages, 140 camera frames lost by the recording")
    assert "the camera went on" in line
    assert "1 other messages lost, 2 missed at the end" in line


def test_a_recording_from_before_frames_lost_reads_as_none_lost() -> None:
    assert "0 camera frames lost" in _recorded({"messages": 3, "lost": 0, "missed_at_end": {}})
