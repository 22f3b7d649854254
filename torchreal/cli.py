"""The ``torchreal`` command line: ``torchreal realize RESPONSE --model DIR [--plot PNG] [--json]``.

Errors in the user's input (a missing or malformed file, a record of the wrong length, a
model directory that does not hold a model) print ``error: ...`` and exit with status 2, as
argparse does for bad arguments; no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="torchreal",
        description="Realization of nonlinear structural parameters (Gluck, Dai and Karplus).",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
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
        help=(
            "a .csv (one column of values, or time,value; optional header) or .npy ((N,) or "
            "(N, 2)) record; another sampling interval is resampled to the model's"
        ),
    )
    realize.add_argument(
        "--model",
        required=True,
        metavar="DIR",
        help="model directory: model.pt, partition.json (+ .npz), calibration.json",
    )
    realize.add_argument(
        "--source-dt",
        type=float,
        default=None,
        metavar="SECONDS",
        help="sampling interval of a one-column record (default: the model's dt)",
    )
    realize.add_argument("--plot", metavar="PNG", help="draw the response and the class's band")
    realize.add_argument("--json", action="store_true", help="print the result as JSON")
    return parser


def _summary(result: dict, response: str) -> str:
    lines = [
        f"response: {response}",
        f"class: {result['class_index']} of {result['num_classes']}  "
        f"(confidence {result['confidence']:.3f})",
        f"distance to the nearest exemplar: {result['distance']:.4g} "
        f"(reject above {result['reject_distance']:.4g})",
        "verdict: "
        + ("REJECTED - the response fits no class well" if result["reject"] else "accepted"),
        "damping band at the knots:",
        f"  {'rate (rad/s)':>14}  {'lower (N m)':>12}  {'upper (N m)':>12}",
    ]
    for rate, low, high in zip(result["knots"], result["lower"], result["upper"], strict=True):
        lines.append(f"  {rate:>14.4g}  {low:>12.4g}  {high:>12.4g}")
    lines.append(
        "class probabilities: "
        + ", ".join(f"{c}: {p:.3f}" for c, p in enumerate(result["probabilities"]))
    )
    return "\n".join(lines)


def _realize(args: argparse.Namespace) -> int:
    from torchreal.realize import load_model, load_response, plot_realization, realize

    model = load_model(args.model)
    calibration = model.calibration
    response = load_response(
        args.response,
        dt=calibration.dt,
        num_samples=calibration.num_samples,
        source_dt=args.source_dt,
    )
    realization = realize(response, model)
    result = realization.to_dict()
    if args.plot:
        path = plot_realization(
            realization, response, args.plot, partition=model.partition, dt=calibration.dt
        )
        result["plot"] = str(path)
    if args.json:
        print(json.dumps({"response": args.response, "model": args.model, **result}, indent=2))
    else:
        reject = result["reject_distance"]
        result["reject_distance"] = float(reject) if isinstance(reject, str) else reject
        print(_summary(result, args.response))
        if args.plot:
            print(f"plot: {result['plot']}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``); return the exit status.

    Args:
        argv: the arguments after the program name.

    Returns:
        int: 0 on success, 2 on bad input (the error printed to stderr as ``error: ...``).
    """
    args = _parser().parse_args(argv)
    try:
        return _realize(args)
    except (OSError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
