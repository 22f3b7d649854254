"""The ``torchreal`` command line.

- ``torchreal train [--config {paper,quick,appendage,quantile_knots,PATH}] [overrides]``: the
  training job (design the classes, train, evaluate, write a model directory); ``torchreal
  train --help`` lists every option.
- ``torchreal realize RESPONSE --model DIR [--start S] [--stop S] [--detrend KIND] [--plot PNG]
  [--json] [--refine] [--emulated]``: classify a measured record (trimmed to the model's window
  from its release, an offset or drift removed on request: :mod:`torchreal.inference.measured`).
- ``torchreal realize DIR_OR_GLOB ... --model DIR [--json] [--refine] [--emulated] [--jobs N |
  --scheduler ADDR]``:
  classify many, one line per record (JSON Lines with ``--json``), in parallel, with a progress
  bar; a bad record gets its error line and the others go on.
- ``torchreal simulate --model DIR --output CSV [--class C | --pattern V,...] [--snr S]``:
  simulate the model's own structure, rebuilt from the directory, and write a record.

Errors in the user's input (a missing or malformed file, a record of the wrong length, a
model directory that does not hold a model or does not match its manifest) print
``error: ...`` and exit with status 2, as argparse does for bad arguments; no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

__all__ = ["main"]


def _nuisance_names(text: str) -> tuple[str, ...]:
    """``--nuisances gain,amplitude``'s names, checked (argparse's type)."""
    from torchreal.inference.nuisance import nuisance_names  # on use: it imports SciPy

    try:
        return nuisance_names([name.strip() for name in text.split(",") if name.strip()])
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error).removeprefix("nuisance: ")) from None


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="torchreal",
        description="Realization of nonlinear structural parameters (Gluck, Dai and Karplus).",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    train = commands.add_parser(
        "train",
        help="train a model directory: design the classes, train, evaluate (--help for options)",
        description="The training job; `torchreal train --help` lists its options.",
        add_help=False,  # the job's own parser answers --help, with every option
    )
    train.add_argument("options", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    realize = commands.add_parser(
        "realize",
        help="classify a measured response: its class of damping curves and how well it fits",
        description=(
            "Classify a measured response with a trained model: the class, its band of damping "
            "torques at the knots, the class probabilities, a confidence and a reject flag."
        ),
    )
    realize.add_argument(
        "response",
        metavar="RESPONSE",
        nargs="+",
        help=(
            "a .csv (one column of values, or time,value; optional header) or .npy ((N,) or "
            "(N, 2)) record; another sampling interval is resampled to the model's. Several "
            "records, a directory of them or a quoted glob pattern ('runs/*.csv') realize "
            "each, one line per record"
        ),
    )
    realize.add_argument(
        "--model",
        required=True,
        metavar="DIR",
        help="model directory (the training job's output): model.pt2, partition.json, "
        "calibration.json, structure.json, manifest.json",
    )
    realize.add_argument(
        "--source-dt",
        type=float,
        default=None,
        metavar="SECONDS",
        help="sampling interval of a one-column record (default: the model's dt)",
    )
    realize.add_argument(
        "--start",
        type=float,
        default=None,
        metavar="SECONDS",
        help="the release, in the record's time base: the model's time 0 (default: found in a "
        "record longer than the model, see --release; else its first sample)",
    )
    realize.add_argument(
        "--stop",
        type=float,
        default=None,
        metavar="SECONDS",
        help="ignore the record after this time; a longer window is trimmed to the model's",
    )
    realize.add_argument(
        "--release",
        choices=("auto", "first"),
        default="auto",
        help="without --start, a record longer than the model is searched for its release "
        "(auto, default: the trigger at 10 %% of the peak, traced back to where the rest before "
        "it ends) or starts at its first sample (first)",
    )
    realize.add_argument(
        "--detrend",
        choices=("none", "offset", "linear"),
        default="none",
        help="remove the sensor's offset or a linear drift (default none), fitted over the rest "
        "before the release when the record holds 16 samples of it, else over the window",
    )
    realize.add_argument("--plot", metavar="PNG", help="draw the response and the class's band")
    realize.add_argument("--json", action="store_true", help="print the result as JSON")
    realize.add_argument(
        "--emulated",
        action="store_true",
        help="also decide by the emulator of the model's training responses (the Bayes "
        "decision with no simulation: its class and probabilities; some seconds to build)",
    )
    realize.add_argument(
        "--refine",
        action="store_true",
        help="also fit the curve with the simulator in the loop: its band, refined class, "
        "probabilities, simulations and seconds",
    )
    realize.add_argument(
        "--noise",
        choices=("white", "proportional"),
        default="white",
        help="the record's noise model for --refine (default white)",
    )
    realize.add_argument(
        "--objective",
        choices=("time", "envelope"),
        default="time",
        help="what --refine fits: the time series (default) or its log-envelope, blind to the "
        "phase (a model whose frequency drifts from the record's)",
    )
    nuisances = realize.add_mutually_exclusive_group()
    nuisances.add_argument(
        "--nuisance",
        action="store_true",
        help="--refine fits the record's gain, offset, time shift and a frequency scale too "
        "(the config's model_error stiffness group in the frequency scale's place; reported "
        "under 'nuisance')",
    )
    nuisances.add_argument(
        "--nuisances",
        type=_nuisance_names,
        default=None,
        metavar="NAMES",
        help="--refine fits these nuisances too, comma-separated, of gain, offset, shift, "
        "frequency, amplitude (the release's) and stiffness (the model-error group's springs)",
    )
    realize.add_argument(
        "--level", type=float, default=0.9, help="the band's probability for --refine (0.9)"
    )
    realize.add_argument(
        "--max-simulations",
        type=int,
        default=None,
        metavar="N",
        help=(
            "the most simulations --refine may use (default 12 (K + 1) for K knots: 60 for 4; "
            "twice that for an unknown with a stiffness, fitted in stages)"
        ),
    )
    realize.add_argument(
        "--jobs",
        type=int,
        default=1,
        metavar="N",
        help="local worker processes for many records (default 1: this process)",
    )
    realize.add_argument(
        "--scheduler",
        metavar="ADDR",
        default=None,
        help="realize many records on this Dask scheduler (tcp://host:8786, or local[:N]); "
        "default DASK_SCHEDULER_ADDRESS when set",
    )
    realize.add_argument("--quiet", action="store_true", help="no progress bar for many records")
    realize.add_argument(
        "--expect-digest",
        metavar="HEX",
        default=None,
        help="use the model only if its manifest's SHA-256 is HEX (the 'model digest' realize "
        "prints; --json: model_digest): pins one model, refusing any other or altered one",
    )
    simulate = commands.add_parser(
        "simulate",
        help="simulate the model's structure and write a record (test data for realize)",
        description=(
            "Rebuild the structure a model was trained on from its directory alone, simulate "
            "one damping curve (a class's centre, or given values at the knots), add white "
            "noise, and write the record as a time,value CSV that realize reads."
        ),
    )
    simulate.add_argument("--model", required=True, metavar="DIR", help="model directory")
    simulate.add_argument("--output", required=True, metavar="CSV", help="the record to write")
    which = simulate.add_mutually_exclusive_group()
    which.add_argument(
        "--class",
        dest="class_index",
        type=int,
        default=0,
        metavar="C",
        help="simulate the centre of class C (default 0)",
    )
    which.add_argument(
        "--pattern",
        metavar="V,...",
        help="the unknown's values at the knots, comma separated (several curves: end to end)",
    )
    simulate.add_argument(
        "--snr",
        type=float,
        default=None,
        help="add white noise of rms(response) / SNR (default: none)",
    )
    simulate.add_argument("--seed", type=int, default=0, help="seed of the noise")
    return parser


def _verdict(refined: dict) -> str:
    """How the fit ended: converged and explained, converged and a misfit, or out of budget."""
    if not refined.get("converged", True):
        return (
            f"NOT CONVERGED - the budget of {refined['simulations']} simulations ran out before "
            f"the fit settled (residual {refined['misfit_ratio']:.2f} x the noise so far); give "
            "a larger --max-simulations"
        )
    if refined["misfit"]:
        return (
            f"MISFIT - the model does not explain this record (residual "
            f"{refined['misfit_ratio']:.1f} x the noise)"
        )
    return f"converged, residual {refined['misfit_ratio']:.2f} x the noise"


def _axes(labels: dict[str, Any]) -> tuple[str, float, str, str]:
    """The knots' label and scale, the unknown's kind and unit, from the manifest's ``labels``.

    A directory written before the manifest kept them reads as the station's first models did:
    the rate in rad/s, the damping torque in N m.
    """
    x_label = str(labels.get("x", "rate (rad/s)"))
    y_label = str(labels.get("y", "damping torque (N m)"))
    opening, closing = y_label.rfind("("), y_label.rfind(")")
    unit = y_label[opening + 1 : closing] if 0 <= opening < closing else y_label
    kind = y_label.split()[0] if y_label.split() else "damping"
    return x_label, float(labels.get("x_scale", 1.0)), kind, unit


def _curves(result: dict, labels: Any) -> list[tuple[slice, dict[str, Any]]]:
    """Each curve's place in the result's knot lists and its labels (one curve: all of them).

    ``labels`` is the manifest's: a mapping for one curve, a list of them for several.
    """
    sizes = result.get("sizes") or [len(result["knots"])]
    many = labels if isinstance(labels, list) else [labels or {}] * len(sizes)
    ends = [0]
    for size in sizes:
        ends.append(ends[-1] + int(size))
    return [
        (slice(a, b), many[i]) for i, (a, b) in enumerate(zip(ends[:-1], ends[1:], strict=True))
    ]


def _summary(result: dict, response: str, record: str = "", labels: Any = None) -> str:
    curves = _curves(result, labels)
    lines = [
        f"response: {response}",
        *([record] if record else []),
        f"class: {result['class_index']} of {result['num_classes']}  "
        f"(confidence {result['confidence']:.3f})",
        f"distance to the nearest exemplar: {result['distance']:.4g} "
        f"(reject above {result['reject_distance']:.4g})",
        "verdict: "
        + ("REJECTED - the response fits no class well" if result["reject"] else "accepted"),
    ]
    if "emulated" in result:
        emulated = result["emulated"]
        lines.append(
            f"emulated decision: class {emulated['class_index']} "
            f"(probability {max(emulated['probabilities']):.3f})"
        )
    read = result.get("estimate")  # the knot values a model with a regression reads
    for part, axes in curves:
        x_label, x_scale, kind, unit = _axes(axes)
        width = max(14, len(x_label))
        head = f"  {x_label:>{width}}  {f'lower ({unit})':>14}  {f'upper ({unit})':>14}"
        lines += [
            f"{kind} band at the knots"
            + ("" if read is None else ", and the values read off the projection")
            + ":",
            head + ("" if read is None else f"  {f'read ({unit})':>14}"),
        ]
        values = [None] * len(result["knots"][part]) if read is None else read[part]
        for rate, low, high, value in zip(
            result["knots"][part],
            result["lower"][part],
            result["upper"][part],
            values,
            strict=True,
        ):
            row = f"  {x_scale * rate:>{width}.4g}  {low:>14.4g}  {high:>14.4g}"
            lines.append(row + ("" if value is None else f"  {value:>14.4g}"))
    lines.append(
        "class probabilities: "
        + ", ".join(f"{c}: {p:.3f}" for c, p in enumerate(result["probabilities"]))
    )
    refined = result.get("refined")
    if refined is not None:
        level = 100 * refined["level"]
        lines += [
            f"refined: class {refined['class_index']}, {refined['simulations']} simulations in "
            f"{refined['seconds']:.1f} s; " + _verdict(refined),
        ]
        for part, axes in curves:
            x_label, x_scale, kind, unit = _axes(axes)
            width = max(14, len(x_label))
            lines += [
                f"fitted {'' if len(curves) == 1 else kind + ' '}curve at the knots, "
                f"{level:g} % band:",
                f"  {x_label:>{width}}  {f'estimate ({unit})':>16}  {f'lower ({unit})':>14}  "
                f"{f'upper ({unit})':>14}",
            ]
            for rate, value, low, high in zip(
                refined["knots"][part],
                refined["estimate"][part],
                refined["lower"][part],
                refined["upper"][part],
                strict=True,
            ):
                lines.append(
                    f"  {x_scale * rate:>{width}.4g}  {value:>16.4g}  {low:>14.4g}  {high:>14.4g}"
                )
        lines.append(
            "refined probabilities: "
            + ", ".join(
                f"{c}: {p:.3f}" for c, p in enumerate(refined["probabilities"]) if p >= 0.001
            )
        )
        lines += _amplitude_table(refined, *_amplitude_axes(curves))
        nuisance = refined.get("nuisance")
        if nuisance:
            units = {"offset": " (record's unit)", "shift": " s", "phase": " deg (the shift)"}
            lines.append(
                f"nuisances fitted, {level:g} % band: "
                + "; ".join(
                    f"{name} {v['estimate']:.4g} [{v['lower']:.4g}, {v['upper']:.4g}]"
                    + units.get(name, "")
                    for name, v in nuisance.items()
                )
            )
    return "\n".join(lines)


def _amplitude_axes(curves: list[tuple[slice, dict[str, Any]]]) -> tuple[str, float]:
    """The amplitudes' label and scale: the stiffness curve's where there is one."""
    axes = [_axes(labels) for _, labels in curves]
    x_label, x_scale, _, _ = next((a for a in axes if a[2] == "stiffness"), axes[0])
    return x_label, x_scale


def _amplitude_label(x_label: str) -> str:
    """The amplitude's label: ``slide rate (m/s)`` reads ``slide rate amplitude (m/s)``."""
    opening = x_label.rfind("(")
    if opening <= 0:
        return f"{x_label} amplitude"
    return f"{x_label[:opening].rstrip()} amplitude {x_label[opening:]}"


def _amplitude_table(refined: dict, x_label: str, x_scale: float, rows: int = 6) -> list[str]:
    """The dominant mode's damping ratio (%) at a few amplitudes, with bands (and frequency)."""
    if "damping_ratio_error" in refined:
        reason = refined["damping_ratio_error"]
        return [f"damping ratio against amplitude: not available ({reason})"]
    ratio, frequency = refined.get("damping_ratio"), refined.get("frequency")
    if ratio is None or frequency is None:
        return []
    stiffness = ratio["unknown"] != "damping"  # the frequency then changes with amplitude
    amplitude = ratio["amplitude"]
    header = _amplitude_label(x_label)
    width = max(14, len(header))
    where = "at the reference stiffness" if stiffness else "at every amplitude"
    lines = [
        f"equivalent damping ratio of mode {ratio['mode']} ({ratio['mode_frequency_hz']:.4g} Hz "
        f"{where}), {100 * ratio['level']:g} % band:",
        f"  {header:>{width}}  {'ratio (%)':>10}  {'lower (%)':>10}  {'upper (%)':>10}"
        + (f"  {'frequency (Hz)':>14}  {'lower (Hz)':>10}  {'upper (Hz)':>10}" * stiffness),
    ]
    for i in sorted({round(i * (len(amplitude) - 1) / (rows - 1)) for i in range(rows)}):
        line = (
            f"  {x_scale * amplitude[i]:>{width}.4g}  {100 * ratio['estimate'][i]:>10.4g}  "
            f"{100 * ratio['lower'][i]:>10.4g}  {100 * ratio['upper'][i]:>10.4g}"
        )
        if stiffness:
            line += (
                f"  {frequency['estimate'][i]:>14.4g}  {frequency['lower'][i]:>10.4g}  "
                f"{frequency['upper'][i]:>10.4g}"
            )
        lines.append(line)
    return lines


def _curve(refinement: Any, level: float) -> list[tuple[Any, Any, Any, Any]]:
    """Each fitted curve and its band, on 200 abscissae to 5 % past its last knot."""
    import numpy as np

    space, fits = refinement.space, []
    for index, part in enumerate(space.segments):
        rates = np.linspace(0.0, 1.05 * space.knots[part][-1], 200)
        fits.append((rates, *refinement.curve(rates, level, index=index)))
    return fits


def _one_line(result: dict) -> str:
    if "error" in result:
        return f"{result['response']}: error: {result['error']}"
    line = (
        f"{result['response']}: class {result['class_index']} of {result['num_classes']} "
        f"(confidence {result['confidence']:.3f}), "
        + ("REJECTED" if result["reject"] else "accepted")
    )
    emulated = result.get("emulated")
    if emulated is not None:
        line += f"; emulated class {emulated['class_index']}"
    refined = result.get("refined")
    if refined is not None:
        line += (
            f"; refined class {refined['class_index']}"
            + (", MISFIT" if refined["misfit"] else "")
            + ("" if refined.get("converged", True) else ", NOT CONVERGED")
        )
    return line


def _realize_many(args: argparse.Namespace) -> int:
    from torchreal.inference.many import find_records, realize_records

    if args.plot:
        raise ValueError("--plot draws one record: give a single RESPONSE file")
    records = find_records(args.response)
    failed = 0
    for result in realize_records(
        records,
        args.model,
        refine=args.refine,
        noise=args.noise,
        level=args.level,
        max_simulations=args.max_simulations,
        nuisance=args.nuisances or args.nuisance,
        objective=args.objective,
        source_dt=args.source_dt,
        jobs=args.jobs,
        scheduler=args.scheduler,  # None: DASK_SCHEDULER_ADDRESS when set
        progress=not args.quiet,
        expect_digest=args.expect_digest,
        emulated=args.emulated,
        **_record_options(args),
    ):
        failed += "error" in result
        print(json.dumps(result) if args.json else _one_line(result), flush=True)
    if failed:
        print(
            f"error: {failed} of {len(records)} records could not be realized (see their lines)",
            file=sys.stderr,
        )
        return 2
    return 0


def _record_options(args: argparse.Namespace) -> dict[str, Any]:
    return {
        "start": args.start,
        "stop": args.stop,
        "release": args.release,
        "detrend": args.detrend,
    }


def _is_many(responses: list[str]) -> bool:
    import glob
    import os

    # An existing file is one record, even when its name reads as a pattern (trial[2].csv).
    only = responses[0]
    return (
        len(responses) > 1
        or os.path.isdir(only)
        or (glob.has_magic(only) and not os.path.isfile(only))
    )


def _realize(args: argparse.Namespace) -> int:
    if args.refine and not 0 < args.level < 1:
        raise ValueError(f"--level must lie in (0, 1), received {args.level}")
    if _is_many(args.response):
        return _realize_many(args)
    args.response = args.response[0]
    # Imported here, not at the top: ``torchreal --help`` should not wait for torch to load.
    from torchreal.inference import load_record, plot_realization, realize
    from torchreal.inference.realization import sensor_count
    from torchreal.model import load_model

    model = load_model(args.model, expect_digest=args.expect_digest)
    calibration = model.calibration
    record = load_record(  # its length is checked before anything is resampled
        args.response,
        dt=calibration.dt,
        num_samples=calibration.num_samples,
        source_dt=args.source_dt,
        sensors=sensor_count(model),
        **_record_options(args),
    )
    response = record.values
    realization = realize(record, model, emulated=args.emulated)
    result = realization.to_dict()
    labels = model.manifest.get("labels", {})
    refinement = structure = equivalent = None
    if args.refine:
        from torchreal.inference import refine  # on use, as above
        from torchreal.inference.amplitude import refined_fields

        structure = model.build_structure()
        refinement = refine(
            record,
            model,
            noise=args.noise,
            nuisance=args.nuisances or args.nuisance,
            objective=args.objective,
            max_simulations=args.max_simulations,
            structure=structure,
        )
        result["refined"], equivalent = refined_fields(refinement, structure, args.level)
    if args.plot:
        curves = _curves(result, labels)
        x_labels, x_scales, y_labels = [], [], []
        for _, axes in curves:
            x_label, x_scale, _, _ = _axes(axes)
            x_labels.append(x_label)
            x_scales.append(x_scale)
            y_labels.append(axes.get("y", "damping torque (N m)"))
        extra: dict[str, Any] = {}
        if refinement is not None and structure is not None:
            extra["curve"] = _curve(refinement, args.level)
            fitted_structure = refinement.fitted_structure(structure)
            extra["fitted"] = fitted_structure.simulate(refinement.values)
            if refinement.nuisance is not None:  # the record the fit predicts, as fitted
                extra["fitted"] = refinement.nuisance.predict(extra["fitted"], model.dt)
                extra["notes"] = "nuisances: " + refinement.nuisance.summary()
        if equivalent is not None:
            extra["damping_ratio"] = (
                equivalent.amplitude,
                equivalent.damping_ratio,
                equivalent.damping_ratio_lower,
                equivalent.damping_ratio_upper,
            )
            amplitude_label, extra["amplitude_scale"] = _amplitude_axes(curves)
            extra["amplitude_label"] = _amplitude_label(amplitude_label)
            if equivalent.unknown != "damping":  # the frequency changes with amplitude
                extra["frequency"] = (
                    equivalent.amplitude,
                    equivalent.frequency,
                    equivalent.frequency_lower,
                    equivalent.frequency_upper,
                )
            extra["damping_ratio_title"] = (
                f"equivalent damping ratio of mode {equivalent.mode} "
                f"({equivalent.mode_frequency:.3g} Hz), {100 * args.level:g} % band"
            )
        path = plot_realization(
            realization,
            response,
            args.plot,
            partition=model.partition,
            dt=calibration.dt,
            x_label=x_labels,
            x_scale=x_scales,
            y_label=y_labels,
            structure=structure,  # built when refining: it labels the response
            **extra,
        )
        result["plot"] = str(path)
    if args.json:
        head = {"response": args.response, "model": args.model, "model_digest": model.digest}
        print(json.dumps(head | result, indent=2))
    else:
        reject = result["reject_distance"]
        result["reject_distance"] = float(reject) if isinstance(reject, str) else reject
        print(_summary(result, args.response, record.describe(), labels))
        if args.plot:
            print(f"plot: {result['plot']}")
        print(f"model digest: {model.digest} (pin it with --expect-digest)")
    return 0


def _refuse_inside_a_model(output: str) -> None:
    """A record written into a model directory would replace or add to its files."""
    from pathlib import Path

    from torchreal.model import MANIFEST

    resolved = Path(output).resolve()
    for directory in resolved.parents:
        if (directory / MANIFEST).is_file():
            raise ValueError(
                f"--output {output} lies inside the model directory {directory}; write the "
                "record elsewhere"
            )


def _simulate(args: argparse.Namespace) -> int:
    import numpy as np  # imported on use, as in _realize: --help stays quick

    from torchreal._io import atomic_write
    from torchreal.model import load_model

    model = load_model(args.model)
    _refuse_inside_a_model(args.output)
    if args.pattern is not None:
        try:
            theta = np.array([float(v) for v in args.pattern.split(",")])
        except ValueError:
            raise ValueError(
                f"--pattern must be numbers separated by commas: {args.pattern!r}"
            ) from None
    elif not 0 <= args.class_index < model.num_classes:
        raise ValueError(
            f"--class must lie in [0, {model.num_classes}), received {args.class_index}"
        )
    else:
        theta = model.partition.regions[args.class_index].centre
    if args.snr is not None and not args.snr > 0:
        raise ValueError(f"--snr must be positive, received {args.snr}")
    structure = model.build_structure()
    response = structure.simulate(theta)  # validates the pattern, naming what is wrong
    if args.snr is not None:
        std = np.sqrt(np.mean(response**2)) / args.snr
        response = response + std * np.random.default_rng(args.seed).standard_normal(response.size)
    table = np.column_stack([structure.time, response])
    lines = ["time,response"] + [f"{t:.6f},{v:.9e}" for t, v in table]
    atomic_write(args.output, lambda file: file.write(("\n".join(lines) + "\n").encode()))
    label = int(model.partition.classify(theta)[0])
    print(
        f"wrote {args.output}: {response.size} samples every {structure.dt:g} s; pattern "
        f"{np.array2string(theta, precision=4)} (class {label})"
    )
    return 0


def _train(options: list[str]) -> int:
    from torchreal.lightning.job import main as job  # on use: --help stays quick

    try:
        job(options)
    except SystemExit as done:
        if done.code is None or isinstance(done.code, int):
            return 0 if done.code is None else done.code
        print(f"error: {done.code}", file=sys.stderr)  # an exit with a message
        return 2
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``); return the exit status.

    Args:
        argv: the arguments after the program name.

    Returns:
        int: 0 on success, 2 on bad input (the error printed to stderr as ``error: ...``).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["train"]:
        # Everything after ``train`` belongs to the job's own parser (LightningCLI), which
        # prints ``error: ...`` and exits with status 2 on a bad option or configuration.
        return _train(argv[1:])
    args = _parser().parse_args(argv)
    try:
        return _simulate(args) if args.command == "simulate" else _realize(args)
    except (OSError, ValueError, TypeError, MemoryError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except Exception as error:  # noqa: BLE001 - the promise: an error line, never a traceback
        print(f"error: {type(error).__name__}: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
