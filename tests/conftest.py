"""Shared fixtures for the tests."""

from __future__ import annotations

import pytest

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from lanekeep_env.core.params import Params


@pytest.fixture
def params() -> Params:
    return Params()
