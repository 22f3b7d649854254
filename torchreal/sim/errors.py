"""The simulators' error: one class for every engine (MuJoCo's rollouts, MuJoCo Warp)."""

__all__ = ["SimulationError"]


class SimulationError(ValueError):
    """A simulation diverged or produced values that cannot be physical."""
