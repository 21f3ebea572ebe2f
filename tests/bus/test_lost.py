"""Sequence-gap counting of `hil.bus.lost`."""

from __future__ import annotations

import random

from hypothesis import given
from hypothesis import strategies as st

from hil.bus import Attachment, LossCounter

A = bytes([1] * 16)
B = bytes([2] * 16)


def feed(counter, gid, seqs):
    return [counter.observe(Attachment(seq, 0, gid)) for seq in seqs]


def test_an_unbroken_sequence_loses_nothing():
    counter = LossCounter()
    assert feed(counter, A, range(1, 101)) == [0] * 100
    stats = counter.stats(A)
    assert (stats.received, stats.lost, stats.duplicates, stats.reordered) == (100, 0, 0, 0)
    assert (stats.first_seq, stats.last_seq) == (1, 100)


def test_a_gap_of_k_is_k_lost():
    counter = LossCounter()
    assert feed(counter, A, [1, 2, 6, 7]) == [0, 0, 3, 0]
    assert counter.lost_total == 3


def test_a_late_sample_fills_its_gap_and_counts_as_reordered():
    counter = LossCounter()
    assert feed(counter, A, [1, 3, 2]) == [0, 1, -1]
    assert counter.lost_total == 0
    assert counter.reordered_total == 1


def test_a_repeated_number_is_a_duplicate_not_a_loss():
    counter = LossCounter()
    feed(counter, A, [1, 2, 2, 3, 1])
    assert (counter.lost_total, counter.duplicates_total, counter.received_total) == (0, 2, 5)


def test_publishers_are_counted_apart():
    counter = LossCounter()
    feed(counter, A, [1, 2, 3])
    feed(counter, B, [1, 5])
    assert [s.gid for s in counter.publishers()] == [A, B]
    assert (counter.stats(A).lost, counter.stats(B).lost, counter.lost_total) == (0, 3, 3)


def test_a_late_joiner_has_not_lost_what_came_before_it():
    counter = LossCounter()
    feed(counter, A, [40, 41, 42])
    assert counter.lost_total == 0
    assert counter.stats(A).first_seq == 40


def test_from_first_counts_the_samples_missed_before_the_first_one():
    counter = LossCounter(from_first=True)
    assert feed(counter, A, [4, 5]) == [3, 0]
    assert counter.stats(A).first_seq == 1


def test_an_unseen_publisher_has_zero_counts():
    assert LossCounter().stats(A).received == 0


@given(
    n=st.integers(1, 300),
    drop=st.sets(st.integers(1, 300)),
    dups=st.lists(st.integers(1, 300), max_size=20),
    seed=st.integers(0, 2**32),
)
def test_lost_is_the_count_of_numbers_never_received_whatever_the_order(n, drop, dups, seed):
    sent = [seq for seq in range(1, n + 1) if seq not in drop]
    arrived = sent + [d for d in dups if d in sent]
    random.Random(seed).shuffle(arrived)
    counter = LossCounter(from_first=True)
    returned = feed(counter, A, arrived)
    highest = max(sent, default=0)
    expected_lost = highest - len(set(sent)) if sent else 0
    assert counter.lost_total == expected_lost == sum(returned)
    assert counter.duplicates_total == len(arrived) - len(set(arrived))
    assert counter.received_total == len(arrived)
