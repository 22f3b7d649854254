"""Scale-out: simulations per second in this process and on a Dask LocalCluster, one run.

Every row simulates the same batch of station patterns (the full 50 s records the paper job
designs its classes with), each checked bit-identical to the first row's responses:

- ``local``: ``Structure.simulate`` on MuJoCo's own thread pool, 1 and 2 threads;
- ``dask``: ``simulate(executor=client)`` on a LocalCluster of 1 and 2 single-threaded worker
  processes (loopback), started before the clock runs; the structure is scattered once.

The rounds alternate the rows (local 1, local 2, dask 1, dask 2, then again), so a change in
the machine's load falls on every row alike; the table gives each row's median.

It also prints the sizing table: simulations per core-hour, and what the designs, test sets
and refinements of a few configurations cost, from the rate measured here on one core and the
counts the dichotomy and refine take (exact for the dichotomy, p per class; measured for refine
in results/curves.json).

Usage: python benchmarks/scaling.py [--sims 512] [--rounds 2] [--json results/scaling.json]
"""

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

# Run as a script, only benchmarks/ is on the path; the helpers live in benchmarks._peers.
if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._peers.paper import write_json
from torchreal.sim import SpaceStation, close_client, connect_scheduler

ROOT = Path(__file__).resolve().parents[1]


def _time(call):
    start = time.perf_counter()
    out = call()
    return time.perf_counter() - start, out


def sizing(rate_per_core, refine_per_record):
    """Simulations and core-hours for a few plans, from the measured one-core rate."""
    per_core_hour = 3600.0 * rate_per_core
    plans = [
        # (plan, knots, classes, p, test cases per set, records refined, refine sims per record)
        ("paper job (this README)", 4, 16, 32, 64, 0, refine_per_record[4]),
        ("paper job + refine 1,000 records", 4, 16, 32, 64, 1000, refine_per_record[4]),
        ("7 knots, 64 classes, refine 10,000", 7, 64, 32, 256, 10_000, refine_per_record[7]),
        ("7 knots, 256 classes, refine 100,000", 7, 256, 32, 1024, 100_000, refine_per_record[7]),
    ]
    rows = []
    for name, knots, classes, p, tests, records, per_record in plans:
        design = p * classes
        test_sets = 4 * tests  # validation, uniform, centre, smooth
        refined = round(records * per_record)
        total = design + test_sets + refined
        rows.append(
            {
                "plan": name,
                "knots": knots,
                "classes": classes,
                "samples_per_region": p,
                "test_cases": tests,
                "records": records,
                "design": design,
                "test_sets": test_sets,
                "refine": refined,
                "simulations": total,
                "core_hours": total / per_core_hour,
            }
        )
    return {"simulations_per_core_hour": per_core_hour, "plans": rows}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sims", type=int, default=512, help="simulations per batch (512)")
    parser.add_argument("--rounds", type=int, default=2, help="rounds over the rows (2)")
    parser.add_argument("--json", metavar="PATH", help="write the results as JSON")
    args = parser.parse_args()

    stations = {1: SpaceStation(nthread=1), 2: SpaceStation(nthread=2)}
    patterns = stations[1].parameter_space.sample(args.sims, np.random.default_rng(0))
    stations[2].simulate(patterns[:4])  # warm the thread pool and buffers
    clusters = {}
    for workers in (1, 2):
        client = connect_scheduler(f"local:{workers}")
        stations[1].simulate(patterns[:workers], executor=client)  # workers import torchreal
        clusters[workers] = client

    rows = {
        ("local", 1): lambda: stations[1].simulate(patterns),
        ("local", 2): lambda: stations[2].simulate(patterns),
        ("dask", 1): lambda: stations[1].simulate(patterns, executor=clusters[1]),
        ("dask", 2): lambda: stations[1].simulate(patterns, executor=clusters[2]),
    }
    times = {key: [] for key in rows}
    reference = None
    identical = True
    for round_ in range(args.rounds):
        for key, call in rows.items():
            seconds, out = _time(call)
            times[key].append(seconds)
            if reference is None:
                reference = out
            identical &= bool(np.array_equal(out, reference))
            print(f"round {round_ + 1}: {key[0]} x{key[1]}: {seconds:.1f} s", flush=True)
    for client in clusters.values():
        close_client(client)

    measured = []
    for (engine, cores), values in times.items():
        median = statistics.median(values)
        measured.append(
            {
                "engine": engine,
                "cores": cores,
                "seconds": median,
                "all_seconds": values,
                "simulations_per_second": args.sims / median,
            }
        )
    by = {(r["engine"], r["cores"]): r for r in measured}
    for r in measured:
        r["vs_local_same_cores"] = r["seconds"] / by[("local", r["cores"])]["seconds"]

    curves = json.loads((ROOT / "results" / "curves.json").read_text())
    per_record = {
        4: float(curves["snrs"]["15"]["simulations"]["refine"]),
        7: float(curves["snrs"]["15"]["simulations"]["refine-fine"]),
    }
    results = {
        "simulations": args.sims,
        "rounds": args.rounds,
        "record_seconds": float(stations[1].num_samples * stations[1].dt),
        "machine": f"{os.cpu_count()} CPUs, {platform.processor() or platform.machine()}",
        "bit_identical": identical,
        "rows": measured,
        "refine_simulations_per_record": {str(k): v for k, v in per_record.items()},
        "sizing": sizing(by[("local", 1)]["simulations_per_second"], per_record),
    }

    print(
        f"\n{args.sims} station simulations ({results['record_seconds']:g} s records), median "
        f"of {args.rounds} alternating rounds; responses bit-identical: {identical}"
    )
    print(f"{'engine':<8}{'cores':>6}{'seconds':>10}{'sims/s':>9}{'vs local, same cores':>22}")
    for r in measured:
        print(
            f"{r['engine']:<8}{r['cores']:>6}{r['seconds']:>10.1f}"
            f"{r['simulations_per_second']:>9.2f}{r['vs_local_same_cores']:>22.3f}"
        )
    size = results["sizing"]
    print(f"\n{size['simulations_per_core_hour']:.0f} simulations per core-hour (local, 1 thread)")
    for plan in size["plans"]:
        print(f"{plan['plan']:<40}{plan['simulations']:>10,}{plan['core_hours']:>10.2f} core-h")
    if args.json:
        write_json(args.json, results)


if __name__ == "__main__":
    main()
