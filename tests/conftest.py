"""Shared test fixtures: fixed seeds and a thread count chosen for tiny ops on 2 cores."""

import random

import numpy as np
import pytest


@pytest.fixture(autouse=True)
def _fixed_seeds() -> None:
    random.seed(0)
    np.random.seed(0)
    try:
        import torch
    except ImportError:  # the simulator tests need no torch
        return
    torch.manual_seed(0)
