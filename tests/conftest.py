"""Shared fixtures. Shared helper functions live in ``helpers.py`` beside this file."""

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))

import armtraj  # noqa: E402


@pytest.fixture
def arm():
    return armtraj.Arm()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
