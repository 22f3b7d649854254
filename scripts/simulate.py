"""Simulate the default Space Station Freedom model: responses, their dominant mode, a figure.

It simulates the bounds of the gimbal damping
and random patterns inside them, prints a table, and writes ``responses.npz`` and
``responses.png`` to ``--output-dir``.
"""

import argparse
import time

import numpy as np
import yaml

from torchreal._io import save_npz
from torchreal.configs import config_path
from torchreal.sim import SpaceStation, modal_analysis


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--config", default=str(config_path("station")), help="YAML of SpaceStation keywords"
    )
    parser.add_argument("--num-random", type=int, default=6, help="random patterns to add")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--output-dir", default="outputs/simulate")
    parser.add_argument("--no-plot", action="store_true", help="skip the figure")
    args = parser.parse_args()

    with open(args.config) as file:
        options = yaml.safe_load(file) or {}
    if not isinstance(options, dict):
        raise SystemExit(f"{args.config}: expected a mapping of SpaceStation keywords")
    if "damping_bounds" in options:
        options["damping_bounds"] = tuple(options["damping_bounds"])
    station = SpaceStation(**options)
    space = station.parameter_space
    torques = np.vstack([space.lower, space.upper, space.sample(args.num_random, args.seed)])
    names = ["lower bound", "upper bound"] + [f"random {i}" for i in range(args.num_random)]
    start = time.perf_counter()
    responses = station.simulate(torques, progress=True)
    elapsed = time.perf_counter() - start

    modes = modal_analysis(station, float(np.mean(station.damping_bounds)))
    k = modes.nearest(1.47)
    print(f"{station}\n{len(torques)} simulations in {elapsed:.1f} s on {station.nthread} threads")
    print(
        f"dominant mode {modes.frequencies[k]:.3f} Hz; at c = {np.mean(station.damping_bounds):g} "
        f"N m s/rad the gimbals supply {100 * modes.unknown_share[k]:.0f}% of its damping"
    )
    print(
        f"{'pattern':<14}{'f at knots (N m)':<34}"
        f"{'peak (rad/s^2)':>15}{'end/peak':>10}{'FFT (Hz)':>10}"
    )
    for name, theta, response in zip(names, torques, responses, strict=True):
        spectrum = np.abs(np.fft.rfft(response, 8 * response.size))
        peak_hz = np.fft.rfftfreq(8 * response.size, station.dt)[np.argmax(spectrum)]
        peak = np.abs(response[:200]).max()
        print(
            f"{name:<14}{np.array2string(theta, precision=2):<34}{peak:>15.5f}"
            f"{np.abs(response[-200:]).max() / peak:>10.4f}{peak_hz:>10.3f}"
        )
    path = save_npz(
        f"{args.output_dir}/responses.npz",
        torques=torques,
        responses=responses,
        knots=station.knots,
        time=station.time,
    )
    print(f"wrote {path}")
    if not args.no_plot:
        from torchreal.sim.plots import plot_responses

        figure = plot_responses(
            station, torques, responses, f"{args.output_dir}/responses.png", names
        )
        print(f"wrote {figure}")


if __name__ == "__main__":
    main()
