"""Refine's Levenberg-Marquardt regulariser: mujoco.minimize's factor against torchreal's.

    python benchmarks/refine_regulariser.py [--models DIR] [--structures NAME ...]
        [--cases N] [--json PATH]

Each trial step of refine's fit is a simulation, and a rejected one raises the regulariser by
a factor (``mu_factor`` of ``mujoco.minimize.least_squares``) before the next. For every
structure the suite has trained (``benchmarks/structures.py``'s ``--output-dir``, default
``outputs/structures``), refine fits the first ``--cases`` uniform test cases (default 32) of
the suite's very records (first draw) at SNR inf, 30 and 7.5 with each factor of
:data:`FACTORS`: 10**0.1, mujoco.minimize's default, and 10**0.5,
:data:`torchreal.inference.refinement.MU_FACTOR`. The table gives the share of records whose
class refine gets right, the share whose fit converged inside the default budget, the
simulations per record (mean and most) and the seconds per record, all measured in the same
run on the same records. About 15 minutes for the five structures on one core.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from threadpoolctl import threadpool_limits

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._peers import report
from benchmarks._peers.paper import write_json
from benchmarks._peers.records import draw_records
from benchmarks._tables import refine_regulariser_markdown
from benchmarks.accuracy import is_station, load_problem, window_samples
from benchmarks.structures import SNRS, SUITE, require_suite_models, suite_settings
from torchreal.inference import refine, refinement

ROOT = Path(__file__).resolve().parents[1]
FACTORS = {"mujoco default 10^0.1": 10.0**0.1, "torchreal 10^0.5": 10.0**0.5}
"""The regulariser's factors compared, by the name the table gives them."""
SETTINGS = ("inf", "30", "7.5")


def run_structure(directory: Path, cache_dir: Path, cases: int) -> dict[str, Any]:
    """Every factor on the structure's first ``cases`` records at each of :data:`SETTINGS`."""
    problem = load_problem(directory, cache_dir, None)
    model = problem.model
    structure = model.build_structure(nthread=1)
    patterns, labels, clean = problem.tests["uniform"]
    records = draw_records(
        "uniform",
        patterns,
        labels,
        clean,
        suite_settings(),
        draws=1,
        reference_rms=problem.reference_rms,
        window_samples=window_samples(model),
        station=is_station(model),
    )
    by_key = {s.key: s for s in suite_settings()}
    results: dict[str, Any] = {}
    original = refinement.MU_FACTOR
    try:
        for name, factor in FACTORS.items():
            refinement.MU_FACTOR = factor
            rows = []
            for key in SETTINGS:
                for case in range(min(cases, labels.size)):
                    record = records.records[key][0, case].astype(np.float64)
                    start = time.perf_counter()
                    fitted = refine(
                        record, model, noise=by_key[key].noise_model, structure=structure
                    )
                    rows.append(
                        (
                            fitted.class_index == labels[case],
                            fitted.converged,
                            fitted.simulations,
                            time.perf_counter() - start,
                        )
                    )
            table = np.array(rows, dtype=np.float64)
            results[name] = {
                "factor": factor,
                "records": len(rows),
                "correct": float(table[:, 0].mean()),
                "converged": float(table[:, 1].mean()),
                "mean_simulations": float(table[:, 2].mean()),
                "most_simulations": int(table[:, 2].max()),
                "mean_seconds": float(table[:, 3].mean()),
            }
    finally:
        refinement.MU_FACTOR = original
    return results


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--models",
        type=Path,
        default=ROOT / "outputs" / "structures",
        help="the suite's model directories (benchmarks/structures.py --output-dir)",
    )
    parser.add_argument(
        "--cache-dir", type=Path, default=ROOT / "outputs" / "cache", help="response cache"
    )
    parser.add_argument(
        "--structures", nargs="+", choices=list(SUITE), default=list(SUITE), metavar="NAME"
    )
    parser.add_argument("--cases", type=int, default=32, help="records per SNR (default 32)")
    parser.add_argument("--json", type=Path, help="write the results here")
    args = parser.parse_args(argv)
    if args.cases < 1:
        parser.error(f"--cases must be at least 1, received {args.cases}")
    require_suite_models(parser, args.models, args.structures)
    return args


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = parse_args(argv)
    torch.set_num_threads(1)
    start = time.perf_counter()
    structures = {}
    with threadpool_limits(1):
        for name in args.structures:
            print(f"[{name}]", flush=True)
            structures[name] = run_structure(args.models / name, args.cache_dir, args.cases)
    result = {
        "structures": structures,
        "settings": list(SETTINGS),
        "cases": args.cases,
        "snrs_of_the_suite": list(SNRS),
        "versions": report.versions(),
        "wall_seconds": time.perf_counter() - start,
    }
    print(refine_regulariser_markdown(result))
    if args.json:
        write_json(args.json, result)
        print(f"wrote {args.json}")
    return result


if __name__ == "__main__":
    main()
