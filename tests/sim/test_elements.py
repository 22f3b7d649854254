"""The clamped-actuator decomposition reproduces the piecewise-linear torque exactly."""

import copy

import mujoco
import numpy as np
import pytest

from torchreal.patterns import piecewise_linear
from torchreal.sim.elements import clamp_coefficients


@pytest.mark.parametrize("seed", range(5))
def test_clamp_sum_equals_piecewise_linear(seed):
    rng = np.random.default_rng(seed)
    knots = np.sort(rng.uniform(0.1, 5.0, 6))
    values = rng.uniform(0.0, 3.0, 6)  # falling segments included
    c = clamp_coefficients(knots, values)
    v = np.linspace(-8, 8, 2001)
    clamped = np.sum(c[:, None] * np.clip(v, -knots[:, None], knots[:, None]), axis=0)
    np.testing.assert_allclose(clamped, piecewise_linear(knots, values, v), rtol=0, atol=1e-12)


def _joint_torque(structure, model, data, rate):
    """Total actuator torque on the first unknown joint at joint rate ``rate``."""
    dof = model.jnt_dofadr[structure._joint_id(structure.joints[0])]
    data.qvel[:] = 0.0
    data.qvel[dof] = rate
    mujoco.mj_forward(model, data)
    return data.qfrc_actuator[dof]


def test_station_gimbal_torque_is_minus_f_of_rate_to_1e12(station):
    model = copy.copy(station.mj_model)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    space = station.parameter_space
    for theta in space.sample(5, rng):
        station.configure(model, theta)
        rates = np.linspace(-3, 3, 301) * station.knots[-1]
        torque = np.array([_joint_torque(station, model, data, w) for w in rates])
        expected = -space.curve(theta, rates)
        np.testing.assert_allclose(torque, expected, rtol=0, atol=1e-12)


def test_stiffness_element_is_minus_f_of_deflection(cantilever):
    from tests.sim.conftest import make_cantilever

    structure = make_cantilever(unknown="stiffness", upper=lambda x: 50 * x)
    model = copy.copy(structure.mj_model)
    data = mujoco.MjData(model)
    theta = np.array([1.0, 1.5, 1.6])
    structure.configure(model, theta)
    dof = model.jnt_dofadr[structure._joint_id("root")]
    for q in np.linspace(-0.4, 0.4, 81):
        data.qpos[:] = 0.0
        data.qpos[dof] = q
        mujoco.mj_forward(model, data)
        expected = -piecewise_linear(structure.knots, theta, [q])[0]
        assert data.qfrc_actuator[dof] == pytest.approx(expected, abs=1e-12)
