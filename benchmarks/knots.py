"""Time the station's free decay spends in each segment of the knots, and knots placed by it.

The gimbal rates of the paper model's 64 uniform test patterns over the recorded free decay
(``SpaceStation(sensors=RATE_SENSORS)``) give the share of time in each segment of the default
knots (:func:`torchreal.sim.segment_times`) and the knots at quantiles of the rate magnitude
(:func:`torchreal.sim.quantile_knots`, ``--top`` the last knot's quantile). Train on those
with ``torchreal train --data.knots "[...]"``; the README compares the two runs.

    python benchmarks/knots.py [--top 0.95] [--json PATH]
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._peers.paper import write_json
from torchreal.data.sources import RandomPatterns
from torchreal.sim import SpaceStation, quantile_knots, segment_times
from torchreal.sim.station import RATE_SENSORS


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=64)
    parser.add_argument("--top", type=float, default=0.95, help="quantile of the last knot")
    parser.add_argument("--json", type=Path, help="write the results here")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    station = SpaceStation(sensors=RATE_SENSORS, nthread=2)
    patterns = RandomPatterns(station.parameter_space, args.cases, seed=1).patterns
    rates = station.simulate(np.asarray(patterns))
    current = station.knots
    proposed = quantile_knots(rates, current.size, top=args.top)
    result = {
        "cases": args.cases,
        "top": args.top,
        "max_rate": float(np.abs(rates).max()),
        "knots": {"current": current.tolist(), "proposed": proposed.tolist()},
        "segment_times": {},
        "wall_seconds": None,
    }
    for name, knots in (("current", current), ("proposed", proposed)):
        shares = segment_times(rates, knots)  # (N, K + 1)
        result["segment_times"][name] = {
            "mean": shares.mean(axis=0).tolist(),
            "min": shares.min(axis=0).tolist(),
            "max": shares.max(axis=0).tolist(),
        }
        cells = "  ".join(f"{100 * v:5.1f}" for v in shares.mean(axis=0))
        print(f"{name:9s} knots {np.array2string(knots, precision=6)}: time % {cells}")
    result["wall_seconds"] = time.perf_counter() - start
    print(f"largest rate {result['max_rate']:.3e} rad/s; {result['wall_seconds']:.0f} s")
    if args.json:
        write_json(args.json, result)
    return result


if __name__ == "__main__":
    main()
