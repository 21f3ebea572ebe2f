"""Settings every test shares: the hypothesis profiles.

``ci`` (the default, what ``make test`` and CI run): no deadline, so a stall on a
loaded machine cannot fail a property; a fixed ``max_examples`` for tests that set
none; a fresh seed every session, printed in the summary (``--hypothesis-seed=N``
reruns exactly that session's examples), and ``print_blob`` so each failure also
prints the ``@reproduce_failure`` line that replays it alone. Not derandomized: a
derandomized run meets the same examples every time, so CI would never try a new one.

``dev`` (``HIL_HYPOTHESIS_PROFILE=dev`` or ``--hypothesis-profile=dev``): more
examples, hypothesis's own random seed and example database.
"""

from __future__ import annotations

import os
import secrets

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    deadline=None,
    max_examples=50,
    derandomize=False,
    print_blob=True,
    database=None,  # nothing to replay between CI machines; the printed seed replays
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("dev", deadline=None, max_examples=200, print_blob=True)
settings.load_profile(os.environ.get("HIL_HYPOTHESIS_PROFILE", "ci"))

_SEED = pytest.StashKey[int]()


@pytest.hookimpl(tryfirst=True)
def pytest_configure(config: pytest.Config) -> None:
    """Under ``ci``, choose the session's seed before hypothesis's plugin reads it."""
    profile = config.getoption("hypothesis_profile", None) or settings.get_current_profile_name()
    if profile != "ci":
        return
    given = config.getoption("hypothesis_seed", None)
    seed = int(given) if given is not None else secrets.randbelow(2**32)
    config.option.hypothesis_seed = str(seed)
    config.stash[_SEED] = seed


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    """Print the seed, so any property failure of this session can be rerun."""
    seed = terminalreporter.config.stash.get(_SEED, None)
    if seed is not None:
        terminalreporter.write_line(
            f"hypothesis profile 'ci', seed {seed} (rerun with --hypothesis-seed={seed})"
        )
