"""Fixtures for the optim tests."""

from tests._torch_threads import _one_thread  # noqa: F401
