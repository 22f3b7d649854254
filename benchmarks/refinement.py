"""The paper's iterative refinement against the fit: band width and curve error per simulation.

On uniform test draws of the paper model at one SNR, each record is refined twice: by the
paper's rounds (``refine_rounds``: a dichotomy inside the winning class, classify again,
repeat) and by the simulator-in-the-loop fit (``refine``). For each round and for the fit:
the cumulative simulations, the band's mean width over the knots as a fraction of the space's
width, how often the band holds the true curve (all knots), and the curve error (the rms of
estimate - truth over the gimbal rates the decay visits, weighted by the time spent at each, as a
fraction of the admissible width).

    python benchmarks/refinement.py [--cases 16] [--snr 15] [--rounds 3] [--json P] [--plot P]
        [--model DIR] [--cache-dir DIR]
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

# Run as a script, only benchmarks/ is on the path; the shared helpers live in benchmarks._peers.
if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._peers.paper import add_model_arguments, model_data, model_or_exit, write_json
from torchreal.inference import refine, refine_rounds
from torchreal.sim import SpaceStation
from torchreal.sim.station import RATE_SENSORS


def curve_error(estimate, truth, rates, space):
    """Time-weighted rms of the curve error over the admissible width (see curves.py)."""
    magnitude = np.abs(rates)
    error = space.curve(estimate, magnitude) - space.curve(truth, magnitude)
    width = space.curve(space.upper, magnitude) - space.curve(space.lower, magnitude)
    return float(np.sqrt(np.mean((error / width) ** 2)))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_model_arguments(parser)
    parser.add_argument("--cases", type=int, default=16)
    parser.add_argument("--snr", type=float, default=15.0)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--json", help="write the results here")
    parser.add_argument("--plot", help="write band width and curve error against simulations")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)

    model = model_or_exit(args.model)
    data = model_data(model, args.model, args.cache_dir)
    uniform = data.datasets["uniform"]
    theta = uniform.patterns[: args.cases]
    clean = uniform.clean[: args.cases].double().numpy()
    space = model.partition.space
    width = space.upper - space.lower
    rates = SpaceStation(sensors=RATE_SENSORS).simulate(theta)
    structure = model.build_structure()
    std = float(np.sqrt(np.mean(data.dichotomy.responses**2))) / args.snr
    rng = np.random.default_rng(np.random.SeedSequence(2028))
    rows = {f"round {r}": [] for r in range(args.rounds + 1)}
    rows["refine"] = []
    start = time.perf_counter()
    for i in range(args.cases):
        record = clean[i] + std * rng.standard_normal(clean.shape[1])
        rounds = refine_rounds(record, model, rounds=args.rounds, structure=structure, seed=i)
        for entry in rounds.history:
            lower, upper = np.array(entry["lower"]), np.array(entry["upper"])
            rows[f"round {entry['round']}"].append(
                (
                    entry["simulations"],
                    entry["width"],
                    bool(np.all((lower <= theta[i]) & (theta[i] <= upper))),
                    curve_error(0.5 * (lower + upper), theta[i], rates[i], space),
                )
            )
        fit = refine(record, model, structure=structure)
        lower, upper = fit.band(0.9)
        rows["refine"].append(
            (
                fit.simulations,
                float(np.mean((upper - lower) / width)),
                bool(np.all((lower <= theta[i]) & (theta[i] <= upper))),
                curve_error(fit.values, theta[i], rates[i], space),
            )
        )
    summary = {
        name: {
            "simulations": float(np.mean([v[0] for v in values])),
            "band_width": float(np.mean([v[1] for v in values])),
            "band_holds_truth": float(np.mean([v[2] for v in values])),
            "curve_error": float(np.mean([v[3] for v in values])),
        }
        for name, values in rows.items()
    }
    seconds = time.perf_counter() - start
    print(f"{args.cases} uniform draws at SNR {args.snr:g}; {seconds:.0f} s")
    print(f"{'':>8} {'simulations':>12} {'band width':>11} {'holds truth':>12} {'curve error':>12}")
    for name, row in summary.items():
        print(
            f"{name:>8} {row['simulations']:>12.0f} {row['band_width']:>11.3f} "
            f"{row['band_holds_truth']:>12.2f} {row['curve_error']:>12.4f}"
        )
    if args.json:
        write_json(args.json, {"cases": args.cases, "snr": args.snr, "summary": summary}, indent=2)
    if args.plot:
        from torchreal._plotting import save_figure, subplots

        fig, (a, b) = subplots(1, 2, figsize=(10, 3.8))
        names = [n for n in summary if n.startswith("round")]
        for axis, key, label in (
            (a, "band_width", "band width"),
            (b, "curve_error", "curve error"),
        ):
            axis.plot(
                [summary[n]["simulations"] for n in names],
                [summary[n][key] for n in names],
                "o-",
                label="paper's rounds",
            )
            axis.plot(summary["refine"]["simulations"], summary["refine"][key], "s", label="refine")
            axis.set(xlabel="simulations per record", ylabel=label)
            axis.legend(fontsize=8)
        fig.suptitle(f"{args.cases} uniform draws, SNR {args.snr:g}")
        fig.tight_layout()
        save_figure(fig, args.plot)


if __name__ == "__main__":
    main()
