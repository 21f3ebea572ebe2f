"""The latency budget verdict equals its definition (docs/architecture.md §9)."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.core.budget import budget_report, latency_stats, nearest_rank

MS = 1_000_000
latencies = st.lists(st.integers(0, 400 * MS), min_size=1, max_size=200)
stage_names = st.sampled_from(["decode", "detect", "control", "transport"])


@given(latencies, st.floats(0.5, 100.0))
def test_nearest_rank_is_the_sample_at_rank_ceil_p_n(samples, percent):
    ordered = sorted(samples)
    value = nearest_rank(ordered, percent)
    rank = max(1, math.ceil(percent / 100 * len(ordered)))
    assert value == ordered[rank - 1]
    below = sum(1 for v in ordered if v <= value)
    assert below >= percent / 100 * len(ordered)


@given(latencies)
def test_percentiles_are_ordered(samples):
    s = latency_stats(samples)
    assert min(samples) <= s.p50_ns <= s.p95_ns <= s.p99_ns <= s.max_ns == max(samples)


@given(
    st.dictionaries(stage_names, latencies, min_size=1),
    latencies,
    st.sampled_from([4.0, 8.0, 10.0, 30.0]),
    st.dictionaries(stage_names, st.integers(0, 200 * MS)),
)
def test_the_verdict_equals_its_definition(stages, e2e, fps, budgets):
    report = budget_report(stages, e2e, fps, budgets)
    period = round(1e9 / fps)
    misses = sum(1 for v in e2e if v > period)

    def p99(xs):
        ordered = sorted(xs)
        return ordered[max(1, math.ceil(0.99 * len(ordered))) - 1]

    over = [n for n in stages if n in budgets and p99(stages[n]) > budgets[n]]
    assert report.deadline_misses == misses
    assert list(report.failed_stages) == over
    assert report.passed == (misses == 0 and not over)
    payload = report.to_json()
    assert payload["pass"] is report.passed
    assert payload["budget_ms"] == pytest.approx(period / MS)
    for name in stages:
        assert set(payload["stages"][name]) >= {"p50_ms", "p95_ms", "p99_ms", "max_ms"}


def test_no_end_to_end_samples_is_an_error():
    with pytest.raises(ValueError, match="end-to-end"):
        budget_report({"detect": [1]}, [], 8.0)


@given(st.lists(st.integers(1, 10**9), min_size=1, max_size=50), st.floats(1.0, 60.0))
def test_a_stages_share_is_its_median_over_the_frame_period(samples, fps):
    report = budget_report({"detect": samples, "control": [1]}, samples, fps)
    assert report.shares()["detect"] == report.stages["detect"].p50_ns / report.period_ns
    assert report.to_json()["stage_shares"] == report.shares()
    assert set(report.shares()) == {"detect", "control"}
