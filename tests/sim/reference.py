"""Plain Python ``mj_step`` loops that apply the unknown torque themselves: the references."""

import copy

import mujoco
import numpy as np

from torchreal.patterns import piecewise_linear


def passive_callback_response(structure, theta, *, energy=False):
    """The experiment stepped in Python, the unknown applied through ``mjcb_passive``.

    MuJoCo calls the passive callback inside every forward pass, so each RK4 stage sees the torque
    of its own stage state, as the native actuators do. (Writing ``qfrc_applied`` once per step
    instead freezes the torque over the four stages: not an RK4 reference.)

    Returns the response (num_samples,), and with ``energy=True`` also the mechanical energy
    (num_samples + 1,) at each sample and the unknown's power at every integration step
    (num_samples * substeps + 1,).
    """
    model = copy.copy(structure.mj_model)
    structure.configure(model, np.zeros(structure.num_knots))  # native elements off
    if energy:
        model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    data = mujoco.MjData(model)
    mujoco.mj_setState(
        model, data, structure.plan.initial_state, mujoco.mjtState.mjSTATE_FULLPHYSICS
    )
    dofs = [model.jnt_dofadr[structure._joint_id(j)] for j in structure.joints]

    def torque(rates):
        return -piecewise_linear(structure.knots, theta, rates)

    def passive(m, d):
        d.qfrc_passive[dofs] += torque(d.qvel[dofs])

    control = structure.plan.control
    response, energies, powers = [], [], []
    mujoco.set_mjcb_passive(passive)
    try:
        first = structure.prelude_samples * structure.substeps
        for k in range(control.shape[0]):
            data.ctrl[:] = control[k]
            if k >= first:
                mujoco.mj_forward(model, data)
                powers.append(np.dot(torque(data.qvel[dofs]), data.qvel[dofs]))
                if (k - first) % structure.substeps == 0:
                    response.append(data.sensordata @ structure.plan.sensor_weights)
                    energies.append(data.energy.sum())
            mujoco.mj_step(model, data)
        mujoco.mj_forward(model, data)
        energies.append(data.energy.sum())
        powers.append(np.dot(torque(data.qvel[dofs]), data.qvel[dofs]))
    finally:
        mujoco.set_mjcb_passive(None)
    if energy:
        return np.array(response), np.array(energies), np.array(powers)
    return np.array(response)
