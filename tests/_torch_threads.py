"""One intra-op thread for the torch tests: on the 2 shared cores tiny ops run several times
faster single-threaded (thread wake-up dominates ops on a few hundred elements)."""

import pytest
import torch


@pytest.fixture(autouse=True)
def _one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
