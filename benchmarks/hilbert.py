"""The Hilbert baseline against the truth and the realized curve: damping ratio against amplitude.

For each structure a record is simulated with a nonlinear damping curve (the truth), the
model-free baseline (:func:`torchreal.evaluation.hilbert_damping`) reads damping against
amplitude off it (white noise at ``--snr`` added, the envelope cut at 3 noise stds), and
refine realizes the curve with a small model directory (4 classes, 16 patterns each, as the
tests build one). The truth and the realized curve are turned into the
damping ratio of the structure's decaying mode (:func:`torchreal.evaluation.
equivalent_damping_ratio`, energy per cycle at the unknown's rate amplitude). Structures:

- ``appendage``: the built-in boom, its root rate recorded (``qvel:root``), one dominant mode;
- ``hinge``: one body on one sprung hinge, the simplest single-mode structure;
- ``station``: the built-in station, its accelerometers' mean: several modes (0.47-2 Hz) beat.
  Its rate amplitude is read off a second simulation recording the starboard gimbal's rate.

    python benchmarks/hilbert.py [--output results/hilbert.json]

Runs in a few minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

# Run as a script, only benchmarks/ is on the path; the helpers live in benchmarks._models.
if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._models import write_small_model
from torchreal._io import atomic_write
from torchreal.evaluation import equivalent_damping_ratio, hilbert_damping
from torchreal.inference import refine
from torchreal.sim import SpaceStation, StructureDescription, modal_analysis

# refine's simulations: three times its default for 4 knots (the hinge needs more than 60).
_BUDGET = 180

HINGE = """
<mujoco model="hinge">
  <option timestep="0.01" integrator="RK4" gravity="0 0 0"/>
  <worldbody>
    <body name="arm">
      <joint name="hinge" type="hinge" axis="0 1 0" stiffness="20" damping="0.002"/>
      <geom type="capsule" fromto="0 0 0 1 0 0" size="0.05" mass="1"/>
    </body>
  </worldbody>
  <keyframe><key name="released" qpos="0.1"/></keyframe>
</mujoco>
"""


def _descriptions(workdir: Path) -> dict[str, StructureDescription]:
    (workdir / "hinge.xml").write_text(HINGE)
    return {
        "appendage": StructureDescription.from_config(
            {"appendage": {"duration": 30.0, "sensors": ["qvel:root"]}}
        ),
        "hinge": StructureDescription.from_config(
            {
                "mjcf": str(workdir / "hinge.xml"),
                "joints": ["hinge"],
                "sensors": ["qvel:hinge"],
                "knots": [0.1, 0.2, 0.3, 0.45],
                "lower": 0.02,
                "upper": 0.4,
                "keyframe": "released",
                "duration": 30.0,
                "dt": 0.01,
                "unknown": "damping",
            }
        ),
        "station": StructureDescription.station(duration=30.0),
    }


def _model(directory: Path, description: StructureDescription) -> None:
    """A small model directory: 4 classes of 16 patterns, one exemplar each."""
    write_small_model(directory, description, regions=4, samples=16)


def _row(name: str, description: StructureDescription, workdir: Path, snr: float) -> dict:
    start = time.perf_counter()
    structure = description.build(nthread=1)
    space = structure.parameter_space
    truth = space.lower + np.linspace(0.8, 0.2, space.dim) * (space.upper - space.lower)
    clean = structure.simulate(truth)
    rng = np.random.default_rng(0)
    noise = np.sqrt(np.mean(clean**2)) / snr
    record = clean + noise * rng.standard_normal(clean.size)
    modes = modal_analysis(structure)
    # The noise floor: the envelope of white noise of std s stays under 3 s (Rayleigh).
    baseline = hilbert_damping(record, structure.dt, min_amplitude=3 * noise)
    # The mode the baseline sees: the one nearest its median frequency.
    mode = int(np.argmin(np.abs(modes.frequencies - np.median(baseline.frequency))))
    if name == "station":  # the gimbal's rate amplitude, at the baseline's times
        rate = SpaceStation(duration=30.0, nthread=1, sensors=("qvel:alpha_starboard",))
        gimbal = hilbert_damping(rate.simulate(truth), structure.dt, trim_periods=1.0)
        amplitude = np.interp(baseline.time, gimbal.time, gimbal.amplitude)
    else:
        amplitude = baseline.amplitude
    directory = workdir / name
    _model(directory, description)
    fitted = refine(record, directory, structure=structure, max_simulations=_BUDGET)
    points = np.geomspace(
        0.9 * amplitude.max(),
        max(0.12, 1.1 * amplitude.min() / amplitude.max()) * amplitude.max(),
        6,
    )
    order = np.argsort(amplitude)
    measured = np.interp(points, amplitude[order], baseline.damping_ratio[order])
    true_ratio = equivalent_damping_ratio(space.knots, truth, points, modes, mode=mode)
    realized = equivalent_damping_ratio(space.knots, fitted.values, points, modes, mode=mode)
    return {
        "structure": name,
        "snr": snr,
        "mode_hz": float(modes.frequencies[mode]),
        "rate_amplitude": points.tolist(),
        "truth": true_ratio.tolist(),
        "baseline": measured.tolist(),
        "realized": realized.tolist(),
        "baseline_error": float(np.abs(measured / true_ratio - 1).max()),
        "realized_error": float(np.abs(realized / true_ratio - 1).max()),
        "realized_vs_baseline": float(np.abs(realized / measured - 1).max()),
        "refine_converged": fitted.converged,
        "seconds": time.perf_counter() - start,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default=None, help="write the rows as JSON here")
    parser.add_argument(
        "--snr", type=float, default=30.0, help="white noise of rms(record) / SNR (30)"
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    rows = []
    with tempfile.TemporaryDirectory() as temporary:
        workdir = Path(temporary)
        for name, description in _descriptions(workdir).items():
            rows.append(_row(name, description, workdir, args.snr))
            row = rows[-1]
            print(
                f"{name:>10} ({row['mode_hz']:.3g} Hz, {row['seconds']:.0f} s): largest error "
                f"against the truth, baseline {100 * row['baseline_error']:.1f} %, realized "
                f"{100 * row['realized_error']:.1f} %; realized against baseline "
                f"{100 * row['realized_vs_baseline']:.1f} %",
                flush=True,
            )
            for w, t, b, r in zip(
                row["rate_amplitude"], row["truth"], row["baseline"], row["realized"], strict=True
            ):
                print(f"{'':>12} W {w:9.4g}  truth {t:.4f}  baseline {b:.4f}  realized {r:.4f}")
    if args.output:
        text = json.dumps({"rows": rows}, indent=2) + "\n"
        atomic_write(args.output, lambda file: file.write(text.encode()))
    return 0 if all(math.isfinite(r["baseline_error"]) for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
