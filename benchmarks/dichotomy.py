"""Cost and quality of the top-down dichotomy on the station: where to cut a region.

Runs the dichotomy on the default SpaceStation with each split rule at the same threshold and
budget, and prints one table: regions, simulations (against p x regions), whether every region
ended under the threshold, the regions' variation over the threshold, the Fisher separability
trace(Sb) / trace(Sw), and the wall time.

Usage: python benchmarks/dichotomy.py [--samples-per-region 32] [--relative-threshold 0.05]
       [--max-regions 40]
"""

import argparse
import functools
import time

import numpy as np

from torchreal.features import log_power_features
from torchreal.patterns import dichotomy
from torchreal.sim import SpaceStation, default_window


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples-per-region", type=int, default=32)
    parser.add_argument("--relative-threshold", type=float, default=0.05)
    parser.add_argument("--max-regions", type=int, default=40)
    parser.add_argument("--rules", nargs="+", default=["variance", "midpoint"])
    args = parser.parse_args()

    station = SpaceStation()
    p = args.samples_per_region
    print(
        f"SpaceStation, {station.nthread} threads; p = {p}, relative threshold "
        f"{args.relative_threshold}, at most {args.max_regions} regions"
    )
    print(
        f"{'split':<10}{'regions':>8}{'sims':>7}{'p x R':>7}{'converged':>11}"
        f"{'V/thr mean':>11}{'V/thr max':>10}{'Sb/Sw':>8}{'seconds':>9}"
    )
    for rule in args.rules:
        start = time.perf_counter()
        partition = dichotomy(
            station.parameter_space,
            station.simulate,
            features=functools.partial(
                log_power_features, dt=station.dt, window=default_window(station)
            ),
            samples_per_region=p,
            relative_threshold=args.relative_threshold,
            max_regions=args.max_regions,
            split=rule,
            seed=0,
            progress=True,
        )
        seconds = time.perf_counter() - start
        ratio = partition.variations / partition.threshold
        separability = np.trace(partition.between_class_scatter) / np.trace(
            partition.within_class_scatter
        )
        print(
            f"{rule:<10}{partition.num_classes:>8}{partition.samples.shape[0]:>7}"
            f"{p * partition.num_classes:>7}{partition.info['converged']!s:>11}"
            f"{ratio.mean():>11.2f}{ratio.max():>10.2f}{separability:>8.1f}{seconds:>9.1f}"
        )


if __name__ == "__main__":
    main()
