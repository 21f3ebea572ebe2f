import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.core.drift import DriftEstimate, drift_update

MS = 1_000_000
LAG, FILTER = 0.35, 1.0
speeds = st.floats(-3.0, 3.0)


@given(c=st.tuples(speeds, speeds), d=st.tuples(speeds, speeds), k=st.integers(1, 80))
def test_a_steady_drift_is_found_at_the_filters_rate(c, d, k):
    # Steady command c, the aircraft flies c + d: the still-air velocity stays c
    # and the estimate approaches d as 1 - exp(-t / filter).
    est = DriftEstimate(0, c, (0.0, 0.0))
    for n in range(1, k + 1):
        est = drift_update(est, n * 125 * MS, c, (c[0] + d[0], c[1] + d[1]), LAG, FILTER)
    share = 1.0 - math.exp(-k * 0.125 / FILTER)
    assert est.drift_mps == pytest.approx((d[0] * share, d[1] * share), abs=1e-9)


@given(commands=st.lists(st.tuples(speeds, speeds), min_size=1, max_size=60))
def test_an_aircraft_that_flies_the_nominal_lag_shows_no_drift(commands):
    # Still air: the reported velocity is exactly the command through the lag.
    est, v = DriftEstimate(0), (0.0, 0.0)
    a = 1.0 - math.exp(-0.125 / LAG)
    for n, c in enumerate(commands, start=1):
        v = (v[0] + a * (c[0] - v[0]), v[1] + a * (c[1] - v[1]))
        est = drift_update(est, n * 125 * MS, c, v, LAG, FILTER)
    assert est.drift_mps == pytest.approx((0.0, 0.0), abs=1e-9)


def test_no_time_passed_changes_nothing():
    est = DriftEstimate(5 * MS, (0.2, 0.1), (0.05, -0.02))
    assert drift_update(est, 5 * MS, (1.0, 1.0), (3.0, 3.0), LAG, FILTER) is est
    assert drift_update(est, 4 * MS, (1.0, 1.0), (3.0, 3.0), LAG, FILTER) is est
