"""Native clamped actuators against a Python loop applying the same torque in every RK4 stage."""

import numpy as np

from tests.sim.conftest import make_cantilever
from tests.sim.reference import passive_callback_response
from torchreal.sim import SpaceStation


def test_station_native_damping_equals_passive_callback_reference():
    station = SpaceStation(duration=4.0, nthread=1)
    theta = station.parameter_space.sample(1, np.random.default_rng(3))[0]
    native = station.simulate(theta)
    reference = passive_callback_response(station, theta)
    scale = np.abs(reference).max()
    np.testing.assert_allclose(native, reference, rtol=0, atol=1e-9 * scale)


def test_cantilever_native_damping_equals_reference_with_substeps():
    structure = make_cantilever(substeps=3, nthread=1)
    theta = np.array([0.08, 0.1, 0.3])
    native = structure.simulate(theta)
    reference = passive_callback_response(structure, theta)
    np.testing.assert_allclose(native, reference, rtol=0, atol=1e-9 * np.abs(reference).max())


def test_energy_lost_equals_work_of_gimbal_torque():
    """With structural damping off, the gimbals dissipate all the energy lost in the free decay."""
    station = SpaceStation(duration=20.0, substeps=4, structural_damping=False, nthread=1)
    theta = station.parameter_space.sample(1, np.random.default_rng(5))[0]
    response, energy, power = passive_callback_response(station, theta, energy=True)
    # Simpson's rule on the power at every integration step; the energy from MuJoCo itself.
    h = station.mj_model.opt.timestep
    work = h / 3 * (power[0] + power[-1] + 4 * power[1:-1:2].sum() + 2 * power[2:-1:2].sum())
    lost = energy[0] - energy[-1]
    assert lost > 0
    # The README's figure, 4e-7 (measured 3.97e-7; 6e-2 with structural damping on).
    np.testing.assert_allclose(-work, lost, rtol=4e-7)
    # The native simulation is the same trajectory.
    native = station.simulate(theta)
    np.testing.assert_allclose(native, response, rtol=0, atol=1e-9 * np.abs(response).max())
