"""Shared fixtures for the tests."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from lanekeep_env.core.params import Params

# The same examples on every run: a property that fails in CI fails here too, and a run is
# reproduced by running it again. HYPOTHESIS_PROFILE=explore draws new ones.
settings.register_profile("derandomized", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "derandomized"))


@pytest.fixture
def params() -> Params:
    return Params()
