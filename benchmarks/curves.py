"""Curves outside the piecewise-linear family: how close each method's damping curve comes.

The smooth test curves of the training job (``SmoothCurves``: simulated on a 24-knot grid,
labelled by their values at the model's 4 knots) are realized by the class centre of the
classifier's answer, by ``refine`` (on the model's knots and on a finer grid) and by the
posterior mean of the sbi NPE of ``benchmarks/accuracy.py`` (trained on the same 512
simulations and noisy copies; left out with ``--no-sbi``). The curve error is the rms of
(estimate - truth) over the gimbal rates the free decay visits, weighted by the time it spends
at each (the true curve's own rate trajectory, simulated with the station's gimbal-rate
sensor), as a fraction of the admissible region's width there. The band coverage is how often
refine's 90 % band holds the true curve's values at the knots.

    python benchmarks/curves.py [--quick] [--snrs inf 15 7.5] [--json PATH] [--no-sbi]
        [--model DIR] [--cache-dir DIR]
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

# Run as a script, only benchmarks/ is on the path; the peers live in benchmarks._peers.
if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._peers.paper import add_model_arguments, model_data, model_or_exit, write_json
from benchmarks.accuracy import window_samples
from torchreal.features import log_power_features
from torchreal.inference import realize, refine
from torchreal.patterns import piecewise_linear
from torchreal.sim import SpaceStation
from torchreal.sim.station import RATE_SENSORS


def time_weighted_error(estimate, truth_knots, truth, rates, space):
    """rms over time of (estimate - truth) at |rate(t)|, over the admissible width there.

    Args:
        estimate: (K,) knot values of the estimated curve at ``space.knots``.
        truth_knots: (F,) the fine knots of the true curve.
        truth: (F,) its values there.
        rates: (T,) the gimbal rate over the free decay.
        space: the model's parameter space (for the width of the admissible region).
    """
    magnitude = np.abs(rates)
    error = piecewise_linear(space.knots, estimate, magnitude) - piecewise_linear(
        truth_knots, truth, magnitude
    )
    width = space.curve(space.upper, magnitude) - space.curve(space.lower, magnitude)
    return float(np.sqrt(np.mean((error / np.maximum(width, 1e-300)) ** 2)))


def best_curve(knots, truth_knots, truth, rates, space):
    """The knot values (K,) minimising :func:`time_weighted_error`: a bound for any method."""
    magnitude = np.abs(rates)
    basis = np.stack(
        [piecewise_linear(knots, row, magnitude) for row in np.eye(len(knots))], axis=1
    )
    width = space.curve(space.upper, magnitude) - space.curve(space.lower, magnitude)
    target = piecewise_linear(truth_knots, truth, magnitude) / width
    values, *_ = np.linalg.lstsq(basis / width[:, None], target, rcond=None)
    return values


def _fit_npe(data, model, reference_rms):
    """The accuracy benchmark's sbi NPE, trained on its noisy copies of the 512 simulations."""
    from benchmarks._peers.npe import PosteriorClasses
    from benchmarks._peers.records import training_copies

    designed = data.dichotomy
    records, _, patterns = training_copies(
        designed.responses,
        designed.labels,
        designed.samples,
        copies=10,
        reference_rms=reference_rms,
        window_samples=window_samples(model),
        station=model.structure.kind == "station",
    )
    features = log_power_features(records, dt=model.dt, **model.feature_options)
    return PosteriorClasses(model.partition).fit(features, patterns)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_model_arguments(parser)
    parser.add_argument("--quick", action="store_true", help="16 curves, SNR inf and 15")
    parser.add_argument("--snrs", nargs="+", default=["inf", "15", "7.5"])
    parser.add_argument("--json", help="write the results here")
    parser.add_argument("--no-sbi", action="store_true", help="leave the sbi NPE row out")
    parser.add_argument(
        "--fine-knots",
        nargs="+",
        type=float,
        default=[2.5e-5, 5e-5, 1e-4, 1.5e-4, 3e-4, 4.5e-4, 6e-4],
        help="knots of the refine row on a finer grid (rad/s; the model's knots among them)",
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)

    model = model_or_exit(args.model)
    data = model_data(model, args.model, args.cache_dir)
    smooth = data.datasets["smooth"]
    fine_knots = np.linspace(0.0, model.partition.space.knots[-1], smooth.patterns.shape[1] + 1)[1:]
    cases = 16 if args.quick else smooth.patterns.shape[0]
    snrs = ["inf", "15"] if args.quick else args.snrs
    truth = smooth.patterns[:cases]
    at_knots = piecewise_linear(fine_knots, truth, model.partition.space.knots)
    at_fine_knots = piecewise_linear(fine_knots, truth, np.asarray(args.fine_knots))
    clean = smooth.clean[:cases].double().numpy()
    rates = SpaceStation(knots=fine_knots, sensors=RATE_SENSORS).simulate(truth)
    structure = model.build_structure()
    fine_structure = model.structure.build(knots=args.fine_knots)
    space = model.partition.space
    fine_space = fine_structure.parameter_space
    reference_rms = float(np.sqrt(np.mean(data.dichotomy.responses**2)))
    npe = None if args.no_sbi else _fit_npe(data, model, reference_rms)
    rng = np.random.default_rng(np.random.SeedSequence(2027))
    results = {"cases": cases, "snrs": {}}
    start = time.perf_counter()
    for snr in snrs:
        std = 0.0 if snr == "inf" else reference_rms / float(snr)
        names = ("class-centre", "refine", "refine-fine", "best-4-knots")
        rows = {name: [] for name in names + (() if npe is None else ("sbi-mean",))}
        rows["best-fine-knots"] = []
        covered, covered_fine, cost = [], [], []
        for i in range(cases):
            record = clean[i] + std * rng.standard_normal(clean.shape[1])
            centre = model.partition.regions[realize(record, model).class_index].centre
            if npe is not None:
                mean = npe.posterior_mean(
                    log_power_features(record[None], dt=model.dt, **model.feature_options)
                )[0]
                rows["sbi-mean"].append(
                    time_weighted_error(mean, fine_knots, truth[i], rates[i], space)
                )
            fitted = refine(record, model, structure=structure)
            rows["class-centre"].append(
                time_weighted_error(centre, fine_knots, truth[i], rates[i], space)
            )
            rows["refine"].append(
                time_weighted_error(fitted.values, fine_knots, truth[i], rates[i], space)
            )
            finer = refine(record, model, structure=fine_structure, knots=args.fine_knots)
            rows["refine-fine"].append(
                time_weighted_error(finer.values, fine_knots, truth[i], rates[i], fine_space)
            )
            for name, grid, box in (
                ("best-4-knots", space.knots, space),
                ("best-fine-knots", fine_space.knots, fine_space),
            ):
                values = best_curve(grid, fine_knots, truth[i], rates[i], box)
                rows[name].append(time_weighted_error(values, fine_knots, truth[i], rates[i], box))
            lower, upper = fitted.band(0.9)
            covered.append((lower <= at_knots[i]) & (at_knots[i] <= upper))
            lower, upper = finer.band(0.9)
            covered_fine.append((lower <= at_fine_knots[i]) & (at_fine_knots[i] <= upper))
            cost.append((fitted.simulations, fitted.seconds, finer.simulations, finer.seconds))
        results["snrs"][snr] = {
            "curve_error": {name: float(np.mean(v)) for name, v in rows.items()},
            "band_coverage": float(np.mean(covered)),
            "band_coverage_per_knot": np.mean(covered, axis=0).tolist(),
            "band_coverage_fine": float(np.mean(covered_fine)),
            "band_coverage_fine_per_knot": np.mean(covered_fine, axis=0).tolist(),
            "simulations": {
                "refine": float(np.median([c[0] for c in cost])),
                "refine-fine": float(np.median([c[2] for c in cost])),
            },
            "seconds_per_response": {
                "refine": float(np.median([c[1] for c in cost])),
                "refine-fine": float(np.median([c[3] for c in cost])),
            },
        }
    results["seconds"] = time.perf_counter() - start
    print(f"{cases} smooth curves; curve error = time-weighted rms / admissible width")
    names = list(next(iter(results["snrs"].values()))["curve_error"])
    header = " ".join(f"{n:>15}" for n in names)
    print(f"{'SNR':>6} {header} {'band holds':>11} {'(fine)':>7} {'sims':>5} {'(fine)':>7}")
    for snr, row in results["snrs"].items():
        error, sims = row["curve_error"], row["simulations"]
        print(
            f"{snr:>6} "
            + " ".join(f"{error[n]:>15.4f}" for n in names)
            + f" {row['band_coverage']:>11.3f} {row['band_coverage_fine']:>7.3f}"
            + f" {sims['refine']:>5.0f} {sims['refine-fine']:>7.0f}"
        )
    print(f"{results['seconds']:.0f} s")
    if args.json:
        write_json(args.json, results, indent=2)


if __name__ == "__main__":
    main()
