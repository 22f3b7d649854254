"""Run the torch tests on one intra-op thread.

Measured on the 2 shared cores: the whole suite takes the same time within noise either way
(about 18 s), while tiny ops (a few hundred elements, most of these tests) are no faster with
two threads. One thread makes reduction order independent of the host's thread count, so the
exact-equality tests compare the same arithmetic everywhere.
"""

import pytest
import torch


@pytest.fixture(autouse=True)
def _one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
