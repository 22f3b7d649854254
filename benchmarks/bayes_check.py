"""The linearised Bayes estimate against a posterior that does not linearise; its sampling error.

The README's "Bayes estimate" row (:func:`torchreal.evaluation.linearized_bayes_accuracy`)
takes the response as linear in the knot values over the posterior's width. Here, on the paper
model's uniform test patterns at Table 1's SNRs 30 and 7.5 (white noise, std = the training
set's rms over the SNR), the same noisy records are decided twice: by the linearised posterior,
and by the exact posterior sampled with the simulator itself
(:func:`torchreal.evaluation.sampled_bayes_check`, self-normalised importance sampling, a
proposal of 1.5 and 3 linearised posterior widths). The patterns checked are the ``--points``
whose linearised decision is least often right at SNR 7.5
(where the two could differ at all; a pattern deep inside its class is right under both).

Then the estimate's sampling error over the 64 cases: the standard error of the accuracy with the
cases as the unit (their per-case accuracies over ``--draws`` draws), beside the binomial one.

    python benchmarks/bayes_check.py [--points 4] [--samples 1024] [--draws 20] [--json PATH]
        [--model DIR] [--cache-dir DIR]
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._peers.paper import add_model_arguments, model_data, model_or_exit, write_json
from torchreal.evaluation.bayes import linearized_bayes_correct, sampled_bayes_check

SNRS = (30.0, 7.5)
TABLE1 = (30.0, 15.0, 10.0, 7.5)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_model_arguments(parser)
    parser.add_argument("--points", type=int, default=4, help="patterns checked by sampling")
    parser.add_argument("--samples", type=int, default=1024, help="simulations per pattern, SNR")
    parser.add_argument("--draws", type=int, default=20, help="noisy records per pattern, SNR")
    parser.add_argument("--json", type=Path, help="write the results here")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    model = model_or_exit(args.model)
    data = model_data(model, args.model, args.cache_dir)
    structure = model.build_structure(nthread=2)
    partition = model.partition
    reference_rms = float(data.datasets["train"].clean.pow(2).mean().sqrt())
    uniform = data.datasets["uniform"]
    patterns = np.asarray(uniform.patterns, dtype=np.float64)
    responses = uniform.clean.double().numpy()
    stds = [reference_rms / snr for snr in TABLE1]

    with threadpool_limits(1):
        correct = linearized_bayes_correct(
            structure.simulate, partition, patterns, stds, draws=10, seed=11, responses=responses
        )
    per_case = correct.mean(axis=2)  # (S, N)
    error = {
        f"{snr:g}": {
            "accuracy": float(per_case[s].mean()),
            "standard_error_cases": float(per_case[s].std(ddof=1) / np.sqrt(per_case.shape[1])),
            "standard_error_binomial": float(
                np.sqrt(correct[s].mean() * (1 - correct[s].mean()) / correct[s].size)
            ),
        }
        for s, snr in enumerate(TABLE1)
    }
    print(f"linearised estimate over {patterns.shape[0]} cases x 10 draws:")
    for snr, row in error.items():
        print(
            f"  SNR {snr:>4}: {100 * row['accuracy']:5.1f} %, standard error "
            f"{100 * row['standard_error_cases']:.1f} points (cases), "
            f"{100 * row['standard_error_binomial']:.1f} (binomial)"
        )

    hardest = np.argsort(per_case[TABLE1.index(7.5)], kind="stable")[: args.points]
    rng = np.random.default_rng(np.random.SeedSequence(2031))
    checks = []
    with threadpool_limits(1):
        for n in hardest:
            for snr in SNRS:
                check = sampled_bayes_check(
                    structure.simulate,
                    partition,
                    patterns[n],
                    reference_rms / snr,
                    draws=args.draws,
                    samples=args.samples,
                    rng=rng,
                )
                row = {
                    "case": int(n),
                    "snr": snr,
                    "truth": check.truth,
                    "linearized_correct": float(np.mean(check.linearized == check.truth)),
                    "sampled_correct": float(np.mean(check.sampled == check.truth)),
                    "agreement": float(np.mean(check.linearized == check.sampled)),
                    "mass_difference": float(
                        np.abs(check.linearized_mass - check.sampled_mass).sum(axis=1).mean() / 2
                    ),
                    "effective_samples_median": float(np.median(check.effective_samples)),
                    "nonlinearity": check.nonlinearity,
                    "simulations": check.simulations,
                }
                checks.append(row)
                print(
                    f"  case {n:2d} SNR {snr:>4g}: right {100 * row['linearized_correct']:5.1f} % "
                    f"linearised, {100 * row['sampled_correct']:5.1f} % sampled; the same class "
                    f"on {100 * row['agreement']:5.1f} % of records; total variation "
                    f"{row['mass_difference']:.3f}; ESS {row['effective_samples_median']:.0f}; "
                    f"nonlinearity {row['nonlinearity']:.3g}"
                )
    result = {
        "points": args.points,
        "samples": args.samples,
        "draws": args.draws,
        "reference_rms": reference_rms,
        "checks": checks,
        "agreement": float(np.mean([c["agreement"] for c in checks])),
        "sampling_error": error,
        "wall_seconds": time.perf_counter() - start,
    }
    print(
        f"agreement over {len(checks)} pattern-SNR pairs: {100 * result['agreement']:.1f} %; "
        f"{result['wall_seconds']:.0f} s"
    )
    if args.json:
        write_json(args.json, result)
    return result


if __name__ == "__main__":
    main()
