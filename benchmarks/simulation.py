"""Simulation speed: torchreal's batched native rollouts against plain mj_step loops.

Prints one table, every row measured in this run on the same model and pattern:

- bare ``mj_step`` loop: the limit, MuJoCo stepping the model with the native elements, from
  Python, controls set per step (the slew needs them);
- ``simulate()`` on 1 and on 2 threads;
- the naive way: a Python loop that computes the torque each step and writes ``qfrc_applied``
  (also less accurate: it freezes the torque over the four RK4 stages).

Usage: python benchmarks/simulation.py [--sims 16] [--repeats 3]
"""

import argparse
import copy
import time

import mujoco
import numpy as np

from torchreal.patterns import piecewise_linear
from torchreal.sim import SpaceStation


def bare_loop(station, theta, naive=False):
    model = copy.copy(station.mj_model)
    station.configure(model, np.zeros(station.num_knots) if naive else theta)
    data = mujoco.MjData(model)
    mujoco.mj_setState(model, data, station.plan.initial_state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    control = station.plan.control
    dofs = [model.jnt_dofadr[station._joint_id(j)] for j in station.joints]
    rows = (station.prelude_samples + np.arange(station.num_samples)) * station.substeps
    sensordata = np.empty((control.shape[0], model.nsensordata))
    start = time.perf_counter()
    for k in range(control.shape[0]):
        data.ctrl[:] = control[k]
        if naive:
            data.qfrc_applied[dofs] = -piecewise_linear(station.knots, theta, data.qvel[dofs])
        mujoco.mj_step(model, data)
        sensordata[k] = data.sensordata
    elapsed = time.perf_counter() - start
    return elapsed, sensordata[rows] @ station.plan.sensor_weights


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sims", type=int, default=16, help="simulations per simulate() call")
    parser.add_argument("--repeats", type=int, default=3, help="repeats; medians are reported")
    args = parser.parse_args()

    one, two = SpaceStation(nthread=1), SpaceStation(nthread=2)
    theta = one.parameter_space.sample(args.sims, np.random.default_rng(0))
    nstep = (one.prelude_samples + one.num_samples) * one.substeps
    one.simulate(theta[:2]), two.simulate(theta[:4])  # warm up pools and buffers

    rows = {}
    bare = [bare_loop(one, theta[0])[0] for _ in range(args.repeats)]
    rows["bare mj_step loop (limit)"] = (np.median(bare), 1)
    for name, station in (("simulate(), 1 thread", one), ("simulate(), 2 threads", two)):
        times = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            station.simulate(theta)
            times.append((time.perf_counter() - start) / args.sims)
        rows[name] = (np.median(times), station.nthread)
    naive = [bare_loop(one, theta[0], naive=True) for _ in range(args.repeats)]
    rows["naive Python torque loop"] = (np.median([t for t, _ in naive]), 1)

    native = one.simulate(theta[0])
    naive_error = np.linalg.norm(naive[0][1] - native) / np.linalg.norm(native)
    bare_error = np.abs(bare_loop(one, theta[0])[1] - native).max()

    limit = rows["bare mj_step loop (limit)"][0]
    print(
        f"SpaceStation: nv={one.mj_model.nv}, {nstep} RK4 steps per simulation "
        f"({one.prelude_samples} slew + {one.num_samples} recorded), {args.sims} simulations, "
        f"median of {args.repeats}"
    )
    print(f"{'method':<28}{'threads':>8}{'s/sim':>10}{'us/step':>10}{'sims/s':>9}{'vs limit':>10}")
    for name, (seconds, threads) in rows.items():
        print(
            f"{name:<28}{threads:>8}{seconds:>10.4f}{seconds / nstep * 1e6:>10.2f}"
            f"{1 / seconds:>9.2f}{seconds / limit:>9.2f}x"
        )
    speedup = rows["simulate(), 1 thread"][0] / rows["simulate(), 2 threads"][0]
    print(f"2-thread throughput over 1 thread: {speedup:.2f}x")
    print(f"bare loop vs simulate(): max |difference| {bare_error:.1e} rad/s^2")
    print(
        f"naive loop vs simulate(): relative error {naive_error:.1e} "
        "(torque frozen over RK4 stages)"
    )


if __name__ == "__main__":
    main()
