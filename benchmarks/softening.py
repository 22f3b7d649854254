"""A softening joint realized with a linear spring, and with its stiffness and damping together.

The structure: one mass on a slide joint, released from a deflection of 20 mm, whose spring
softens with amplitude (its secant stiffness 10 % lower at the release than at rest, 5 Hz at
rest) and whose damper is linear (a damping ratio of 1 % at rest). Two models of it:

- the model a user would write first: the same mass on a linear spring at the ring-down's
  mid-amplitude frequency, the damper unknown (4 knots up to the release's rate), refined with
  ``objective="time"`` and ``objective="envelope"``;
- the model torchreal can realize whole: the mass alone, its stiffness and its damping the
  unknown together (two curves of 4 knots each, the spring's bounds 0.8 to 1.2 times the
  rest stiffness, :mod:`torchreal.sim.curves`), refined with both objectives.

A record of the truth with white noise at ``--snr`` is refined; each realized curve (or pair)
gives the damping ratio against amplitude (:func:`torchreal.inference.equivalent_mode`),
compared with the truth's, :math:`\\zeta(W) = c / (2 m \\omega(W))` with :math:`\\omega(W)^2 =
k_{eq}(X) / m` at the deflection amplitude X of rate amplitude :math:`W = \\omega X`
(harmonic balance, :func:`torchreal.evaluation.equivalent_stiffness`), at 12 deflection
amplitudes from a tenth of the release to 95 % of it.

    python benchmarks/softening.py [--snr 30] [--json results/softening.json]

Two minutes on one core.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

# Run as a script, only benchmarks/ is on the path; the helpers live in benchmarks._models.
if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._models import write_small_model
from torchreal._io import atomic_write
from torchreal.evaluation import equivalent_stiffness
from torchreal.inference import equivalent_mode, refine
from torchreal.model import load_model
from torchreal.sim import StructureDescription

MASS = 1.0  # kg
F0 = 5.0  # Hz at rest
K0 = MASS * (2 * math.pi * F0) ** 2  # N/m
X0 = 0.02  # m, the release
SOFTENING = 0.1  # the secant stiffness' fall at X0
ZETA0 = 0.01  # the damper's ratio at rest
C = 2 * MASS * 2 * math.pi * F0 * ZETA0  # N s/m
DT = 0.002
DURATION = 10.0
PEAK_RATE = 2 * math.pi * F0 * X0  # m/s, the release's rate amplitude at rest
RATE_KNOTS = np.array([0.15, 0.35, 0.6, 1.0])  # the damper's knots, fractions of PEAK_RATE
SPREAD_SEEDS = tuple(range(6))  # other noise draws the pair is refined on (the record: 2026)

XML = """
<mujoco model="{name}">
  <option timestep="{dt}" integrator="RK4" gravity="0 0 0"/>
  <worldbody>
    <body name="mass">
      <joint name="slide" type="slide" axis="1 0 0" stiffness="{k}" damping="{c}"/>
      <geom type="box" size="0.05 0.05 0.05" mass="{m}"/>
    </body>
  </worldbody>
  <keyframe><key name="released" qpos="{x0}"/></keyframe>
</mujoco>
"""


def spring_force(x: np.ndarray) -> np.ndarray:
    """The softening spring, N: k0 x (1 - s (x / X0)^2), its secant 1 - s at the release."""
    return K0 * x * (1.0 - SOFTENING * (x / X0) ** 2)


def _slider(
    workdir: Path, name: str, *, k: float, c: float, **unknown: Any
) -> StructureDescription:
    """The mass on its slide joint, its own spring ``k`` and damper ``c``, the ``unknown``'s
    options (``knots``, bounds, ``unknown``) those of its description."""
    path = workdir / f"{name}.xml"
    path.write_text(XML.format(name=name, dt=DT, k=k, c=c, m=MASS, x0=X0))
    return StructureDescription.from_config(
        {
            "mjcf": str(path),
            "joints": ["slide"],
            "sensors": ["qvel:slide"],
            "keyframe": "released",
            "duration": DURATION,
            "dt": DT,
            **unknown,
        }
    )


def truth(workdir: Path) -> tuple[Any, np.ndarray]:
    """The truth's structure (its spring the unknown, set to the softening curve) and values."""
    knots = X0 * np.linspace(0.1, 1.2, 12)
    description = _slider(
        workdir,
        "truth",
        k=0.0,
        c=C,
        knots=knots.tolist(),
        lower=0.5 * K0,
        upper=1.5 * K0,
        unknown="stiffness",
    )
    return description.build(nthread=1), spring_force(knots)


def frequency_at(deflection: np.ndarray) -> np.ndarray:
    """The truth's angular frequency at deflection amplitude X, rad/s (harmonic balance)."""
    grid = X0 * np.linspace(0.01, 1.2, 400)
    k_eq = equivalent_stiffness(grid, spring_force(grid), deflection)
    return np.sqrt(k_eq / MASS)


def model_description(workdir: Path) -> StructureDescription:
    """The user's model: a linear spring at the mid-amplitude frequency, the damper unknown."""
    k = MASS * frequency_at(np.array([0.5 * X0]))[0] ** 2
    return _slider(
        workdir,
        "model",
        k=k,
        c=0.0,
        knots=(PEAK_RATE * RATE_KNOTS).tolist(),
        lower=0.0,
        upper=3.0 * C,
        unknown="damping",
    )


def together_description(workdir: Path) -> StructureDescription:
    """The mass alone, its stiffness and damping the unknown: two curves of 4 knots."""
    stiffness = {
        "kind": "stiffness",
        "knots": (X0 * np.array([0.25, 0.5, 0.75, 1.0])).tolist(),
        "lower": 0.8 * K0,
        "upper": 1.2 * K0,
    }
    damping = {"kind": "damping", "knots": (PEAK_RATE * RATE_KNOTS).tolist(), "upper": 3.0 * C}
    return _slider(workdir, "together", k=0.0, c=0.0, unknown=[stiffness, damping])


def train(directory: Path, description: StructureDescription) -> None:
    """A small model directory: 4 classes of 16 patterns, one exemplar each."""
    write_small_model(directory, description, regions=4, samples=16)


def run(snr: float, workdir: Path) -> dict[str, Any]:
    true_structure, true_values = truth(workdir)
    clean = true_structure.simulate(true_values)
    rng = np.random.default_rng(2026)
    record = clean + clean.std() / snr * rng.standard_normal(clean.size)
    # Rate amplitudes over the decay: from the release's down to a tenth of it.
    deflections = X0 * np.geomspace(0.1, 0.95, 12)
    omega = frequency_at(deflections)
    rates = omega * deflections
    zeta_true = C / (2 * MASS * omega)
    rows: dict[str, Any] = {
        "amplitude": rates.tolist(),
        "deflection": deflections.tolist(),
        "truth": zeta_true.tolist(),
        "frequency_truth": (omega / (2 * math.pi)).tolist(),
    }
    # The linear model's fits keep the budget they were first measured with; the pair's take
    # refine's default, twice 12 (K + 1) for its staged time-domain fit (216 for 8 knots).
    fits = (
        ("", model_description(workdir), {"amplitudes": rates}, 120),
        ("together_", together_description(workdir), {"amplitudes": deflections}, None),
    )
    for prefix, description, at, budget in fits:
        directory = workdir / f"{prefix}model"
        train(directory, description)
        model = load_model(directory)
        structure = model.build_structure()
        for objective in ("time", "envelope"):
            rows[prefix + objective] = _fit(
                record, model, structure, objective, at, zeta_true, budget
            )
            row = rows[prefix + objective]
            print(
                f"{prefix + objective:>18}: damping ratio error median "
                f"{100 * row['median_relative_error']:.1f} %, largest "
                f"{100 * row['largest_relative_error']:.1f} %; misfit ratio "
                f"{row['misfit_ratio']:.2f}{' (MISFIT)' if row['misfit'] else ''}, "
                f"{row['simulations']} simulations",
                flush=True,
            )
    # The pair's time-domain fit (the loop's last model) on other noise draws: the spread.
    errors = []
    for seed in SPREAD_SEEDS:
        other = clean + clean.std() / snr * np.random.default_rng(seed).standard_normal(clean.size)
        errors.append(_fit(other, model, structure, "time", at, zeta_true, None))
    rows["together_time_spread"] = {
        "seeds": list(SPREAD_SEEDS),
        "largest_relative_error": [e["largest_relative_error"] for e in errors],
        "converged": [e["converged"] for e in errors],
    }
    largest = rows["together_time_spread"]["largest_relative_error"]
    print(
        f"together_time on seeds {SPREAD_SEEDS[0]} to {SPREAD_SEEDS[-1]}: largest error "
        f"{100 * min(largest):.1f} to {100 * max(largest):.1f} %",
        flush=True,
    )
    return rows


def _fit(
    record: np.ndarray,
    model: Any,
    structure: Any,
    objective: str,
    at: dict[str, np.ndarray],
    zeta_true: np.ndarray,
    budget: int | None,
) -> dict[str, Any]:
    """One refine of ``record`` and its damping ratio against the truth's."""
    began = time.perf_counter()
    fit = refine(record, model, structure=structure, objective=objective, max_simulations=budget)
    mode = equivalent_mode(structure, fit.knots, fit.values, fit.posterior.samples, **at)
    error = np.abs(mode.damping_ratio / zeta_true - 1.0)
    return {
        "damping_ratio": mode.damping_ratio.tolist(),
        "lower": mode.damping_ratio_lower.tolist(),
        "upper": mode.damping_ratio_upper.tolist(),
        "largest_relative_error": float(error.max()),
        "median_relative_error": float(np.median(error)),
        "frequency": mode.frequency.tolist(),
        "misfit_ratio": fit.misfit_ratio,
        "misfit": fit.misfit,
        "converged": fit.converged,
        "simulations": fit.simulations,
        "seconds": time.perf_counter() - began,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--snr", type=float, default=30.0, help="the record's SNR (30)")
    parser.add_argument("--json", type=Path, help="write the results here")
    args = parser.parse_args(argv)
    if not args.snr > 0:
        parser.error(f"--snr must be positive, received {args.snr}")
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as workdir:
        rows = run(args.snr, Path(workdir))
    output = {"snr": args.snr, "softening": SOFTENING, "zeta0": ZETA0, "f0_hz": F0, **rows}
    if args.json is not None:
        text = json.dumps(output, indent=2) + "\n"
        atomic_write(args.json, lambda file: file.write(text.encode()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
