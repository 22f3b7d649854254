r"""Realize a measured response: which class of damping curves explains it, and how well.

A trained model directory (written by the training job, read and verified by
:mod:`torchreal.model`) holds the classifier as ``torch.export`` programs (``model.pt2``,
``model_scores.pt2``; never unpickled), the pattern classes (``partition.json``), the
calibration (``calibration.json``: the record the classifier expects, the reject threshold, the
scale of the probabilities and of the records) and the structure's description.

:func:`realize` classifies one response and reports its class's band of damping curves, the
class scores, a confidence and a reject flag:

.. math::

    p_c = \operatorname{softmax}(z / \sigma^2)_c, \qquad z_c = \max_{i:\ell_i = c}
    \left(Y^T Q_i - \tfrac12 |Q_i|^2\right), \qquad
    d = \min_i |Y - Q_i|,

with Y the projected features, :math:`Q_i` the exemplars and :math:`\ell_i` their classes.
Since :math:`-\tfrac12|Y - Q_i|^2 = u_i - \tfrac12|Y|^2`, ``softmax(z)`` is the posterior of
the classes when each class is a unit-variance Gaussian about its best exemplar in the projected
space, with equal priors. The Fisher rows have unit norm, so the within-class spread in the
projected space is whatever the features give (on the station, far below 1, which makes
``softmax(z)`` nearly uniform); ``calibration.json`` may therefore carry a ``temperature``
:math:`\sigma^2`, the within-class variance per projected dimension, and ``p`` is then the
posterior under Gaussians of variance :math:`\sigma^2` (default 1: the plain softmax). The
confidence is :math:`\max_c p_c`. It compares the classes with one another only, so a response
that fits no class at all could still get a confident answer; the reject flag answers that:
``d`` beyond the calibrated ``reject_distance``, and a rejected response's confidence is 0. A
record whose rms lies more than a factor 10 outside the calibration responses' (``rms_min``,
``rms_max``: another unit, another sensor), or with values whose power would overflow, is
refused with a ``ValueError`` rather than classified. :mod:`torchreal.inference` goes on from the
class to the curve itself.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray
from scipy.signal import hilbert

from torchreal._plotting import per_curve, save_figure, subplots
from torchreal.evaluation.emulated import EmulatedLikelihood
from torchreal.inference.measured import (
    Detrend,
    MeasuredRecord,
    Release,
    load_record,
    prepare_record,
)
from torchreal.model import Calibration, TrainedModel, as_model
from torchreal.model import load_model as load_model  # 0.2's torchreal.realize.load_model
from torchreal.patterns import Partition, PiecewiseLinearSpace
from torchreal.sim import Structure
from torchreal.sim.station import ACCELEROMETERS

__all__ = ["Realization", "plot_realization", "realize"]

# A record whose rms lies more than this factor outside the range of the calibration responses'
# rms is refused rather than classified: it is in another unit (mm/s against m/s is a factor
# 1000, degrees against radians 57) or from another sensor. A gain a few per cent off, a record
# trimmed short or noisier than the calibration's, stays well inside it.
_SCALE_FACTOR = 10.0
# The largest magnitude whose square, summed over a window, stays finite in float32.
_LARGEST = 1e18


@dataclass(frozen=True)
class Realization:
    """The answer for one response.

    Attributes:
        class_index: the winning class c (the classifier's maxnet).
        knots: ``(K,)`` knot abscissae, in the structure's units
            (:meth:`~torchreal.sim.Structure.units`: rad/s for a hinge's damping, m/s for a
            slide joint's).
        lower: ``(K,)`` lower value of the unknown for class c at the knots (N m for a
            torque, N for a force).
        upper: ``(K,)`` upper value at the knots, the same unit.
        scores: ``(C,)`` best-exemplar score of each class, squared projected-feature units.
        probabilities: ``(C,)`` ``softmax(scores / temperature)`` (see the module docstring).
        confidence: ``max(probabilities)`` for an accepted response; 0 for a rejected one (the
            probabilities compare the classes with one another, and say nothing of a response
            that fits none of them).
        distance: distance from the projected features to the nearest exemplar.
        reject_distance: the calibrated threshold on ``distance``.
        reject: ``distance > reject_distance``: the response fits no class well.
        record: what was done to a measured record to make it the input (its release, the
            trimming, the offset and drift removed); None for an array of the model's length
            realized as it is.
        estimate: ``(K,)`` the knot values the first stage reads off its projection, in the
            unknown's units, clipped to the space (a model trained with
            ``model.regression``: its exemplars are knot values); None for the paper's layers.
            Refine starts from it.
        emulated_class: the class of most posterior mass under the emulator of the model's
            training responses (:class:`~torchreal.evaluation.emulated.EmulatedLikelihood`,
            ``realize(..., emulated=True)``); None when not asked for.
        emulated_probabilities: ``(C,)`` those posterior masses; None likewise.
    """

    class_index: int
    knots: NDArray[np.float64]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    scores: NDArray[np.float64]
    probabilities: NDArray[np.float64]
    confidence: float
    distance: float
    reject_distance: float
    reject: bool
    record: MeasuredRecord | None = None
    sizes: tuple[int, ...] | None = None
    """The knots of each curve of an unknown of several, in order; None for one curve."""
    estimate: NDArray[np.float64] | None = None
    emulated_class: int | None = None
    emulated_probabilities: NDArray[np.float64] | None = None

    @property
    def num_classes(self) -> int:
        """C."""
        return int(self.scores.shape[0])

    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready fields (arrays as lists; an infinite threshold as ``"inf"``).

        ``record`` (:meth:`MeasuredRecord.to_dict`) is there when ``record`` is.
        """
        fields = {
            "class_index": self.class_index,
            "num_classes": self.num_classes,
            "knots": self.knots.tolist(),
            "lower": self.lower.tolist(),
            "upper": self.upper.tolist(),
            "scores": self.scores.tolist(),
            "probabilities": self.probabilities.tolist(),
            "confidence": self.confidence,
            "distance": self.distance,
            "reject_distance": (
                self.reject_distance if math.isfinite(self.reject_distance) else "inf"
            ),
            "reject": self.reject,
        }
        if self.record is not None:
            fields["record"] = self.record.to_dict()
        if self.sizes is not None:
            fields["sizes"] = list(self.sizes)
        if self.estimate is not None:
            fields["estimate"] = self.estimate.tolist()
        if self.emulated_class is not None and self.emulated_probabilities is not None:
            fields["emulated"] = {
                "class_index": self.emulated_class,
                "probabilities": self.emulated_probabilities.tolist(),
            }
        return fields


Response = ArrayLike | torch.Tensor | str | os.PathLike[str] | MeasuredRecord

Curve = tuple[ArrayLike, ArrayLike, ArrayLike, ArrayLike]
"""A fitted curve for :func:`plot_realization`: ``(abscissae, estimate, lower, upper)``."""


def sensor_count(model: TrainedModel) -> int:
    """The sensors whose mean is the model's response (a record may give one column each)."""
    options = model.structure.options
    if "sensors" in options:
        sensors = options["sensors"]
        return 1 if isinstance(sensors, str) else len(sensors)
    if model.structure.kind == "station":
        return len(ACCELEROMETERS)
    return 1


def as_record(
    response: Response,
    model: TrainedModel,
    *,
    start: float | None = None,
    stop: float | None = None,
    release: Release = "auto",
    detrend: Detrend = "none",
    source_dt: float | None = None,
) -> NDArray[np.float64] | MeasuredRecord:
    """The response as the model's input: an array of its length as it is, else prepared.

    A path is read by :func:`~torchreal.inference.measured.load_record`; an array of another
    length, of one column per sensor, or with any of the options, by
    :func:`~torchreal.inference.measured.prepare_record` (sampled every ``source_dt``, default
    the model's ``dt``); a ``(num_samples,)`` array with none of them is returned unchanged.
    """
    calibration = model.calibration
    options: dict[str, Any] = {
        "dt": calibration.dt,
        "num_samples": calibration.num_samples,
        "source_dt": source_dt,
        "sensors": sensor_count(model),
        "start": start,
        "stop": stop,
        "release": release,
        "detrend": detrend,
    }
    if isinstance(response, MeasuredRecord):
        return response
    if isinstance(response, str | os.PathLike):
        return load_record(response, **options)
    if isinstance(response, torch.Tensor):
        response = response.detach().cpu().numpy()
    array = np.asarray(response, dtype=np.float64)
    plain = start is None and stop is None and detrend == "none" and source_dt is None
    if plain and array.ndim == 1 and array.shape[0] <= calibration.num_samples:
        return array  # the model's record, or a shorter one _as_response refuses by shape
    return prepare_record(array, **options)


def _as_response(
    response: ArrayLike | MeasuredRecord, calibration: Calibration
) -> NDArray[np.float64]:
    """The record as the classifier's input, checked: length, finiteness, magnitude, scale."""
    if isinstance(response, MeasuredRecord):
        try:
            return _check_scale(response.values, calibration)
        except ValueError as error:
            raise ValueError(f"{response.source}: {error}") from None
    array = np.asarray(response, dtype=np.float64)
    if array.shape != (calibration.num_samples,):
        raise ValueError(
            f"response must have shape ({calibration.num_samples},), {calibration.num_samples} "
            f"samples every {calibration.dt:g} s, received shape {array.shape}"
        )
    if not np.isfinite(array).all():
        raise ValueError(
            f"response must be finite, received NaN or inf at samples "
            f"{np.flatnonzero(~np.isfinite(array))[:5].tolist()}"
        )
    return _check_scale(array, calibration)


def _check_scale(array: NDArray[np.float64], calibration: Calibration) -> NDArray[np.float64]:
    peak = float(np.abs(array).max())
    if peak > _LARGEST:
        raise ValueError(
            f"response holds a value of magnitude {peak:.3g}, beyond {_LARGEST:g}: its power "
            "would overflow; is the record in the right unit?"
        )
    rms = float(np.sqrt(np.mean(array**2)))
    low, high = calibration.rms_min / _SCALE_FACTOR, calibration.rms_max * _SCALE_FACTOR
    if not low <= rms <= high:
        raise ValueError(
            f"response has rms {rms:.3g}, while the model was calibrated on responses of rms "
            f"{calibration.rms_min:.3g} to {calibration.rms_max:.3g}: more than a factor "
            f"{_SCALE_FACTOR:g} away, so it is not classified (another unit or sensor?)"
        )
    return array


def realize(
    response: Response,
    model_dir: str | os.PathLike[str] | TrainedModel,
    *,
    start: float | None = None,
    stop: float | None = None,
    release: Release = "auto",
    detrend: Detrend = "none",
    source_dt: float | None = None,
    emulated: bool = False,
) -> Realization:
    """Classify one measured response and report its band of damping curves.

    A record of the model's duration is realized as it is. A longer one is trimmed to the
    model's window from its release (``start``, or found by
    :func:`~torchreal.inference.measured.find_release`), a shorter one refused with both
    lengths; a record of one column per sensor is averaged; ``detrend`` removes an offset or a
    linear drift (:mod:`torchreal.inference.measured` gives each rule). ``record`` of the
    result says what was done.

    Args:
        response: a path to a ``.csv``/``.npy`` record (read by
            :func:`~torchreal.inference.measured.load_record`, resampled to the model's
            ``dt``), the response itself, ``(T,)`` or ``(T, sensors)`` samples every
            ``source_dt`` (default ``dt``; rad/s^2 for the station), or a record already
            prepared (:class:`~torchreal.inference.measured.MeasuredRecord`).
        model_dir: a model directory, or one already loaded with :func:`load_model`.
        start: the release, s in the record's time base; default found (a longer record) or
            the first sample.
        stop: drop the samples after this time, s.
        release: without ``start``: ``"auto"`` (find it) or ``"first"`` (the first sample).
        detrend: remove ``"offset"`` or ``"linear"`` drift; default ``"none"``.
        source_dt: the sampling interval of a record without time stamps, s.
        emulated: also decide by the emulator of the model's training responses
            (:func:`emulated_likelihood`): ``emulated_class`` and ``emulated_probabilities``.

    Returns:
        Realization: the class, its torque band at the knots, scores, probabilities, confidence,
        nearest-exemplar distance, reject flag and what was done to the record (see the
        module docstring).

    Raises:
        FileNotFoundError: a missing response file or model file.
        ValueError: a bad response (format, sampling, length, non-finite values, scale; a
            record read from a file is named) or model; ``emulated`` with a model directory
            that holds no ``emulator.npz``.
    """
    model = as_model(model_dir)
    emulator = emulated_likelihood(model) if emulated else None
    record = as_record(
        response,
        model,
        start=start,
        stop=stop,
        release=release,
        detrend=detrend,
        source_dt=source_dt,
    )
    values = _as_response(record, model.calibration)
    x = torch.from_numpy(values).to(model.dtype)[None]
    with torch.no_grad():
        try:
            winner = int(model.program(x)[0])
            scores, embedded = (y[0].double() for y in model.scores_program(x))
        except (RuntimeError, AssertionError) as error:  # the program's own input checks
            first = str(error).strip().splitlines()[0] if str(error).strip() else repr(error)
            name = f"{record.source}: " if isinstance(record, MeasuredRecord) else ""
            raise ValueError(f"{name}the model refused the response: {first}") from None
    # The maxnet computes argmax exactly; a non-strict one answers -1 when it does not converge.
    class_index = winner if winner >= 0 else int(scores.argmax())
    distance = float(torch.cdist(embedded[None], model.exemplars.double()).min())
    region = model.partition.regions[class_index]
    probabilities = torch.softmax(scores / model.calibration.temperature, dim=0)
    reject = distance > model.calibration.reject_distance
    estimate = None
    if model.manifest.get("embedding", {}).get("space") == "knot_values":
        space = model.partition.space
        unit = np.clip(embedded.numpy(), 0.0, 1.0)
        estimate = space.lower + unit * (space.upper - space.lower)
    masses = None if emulator is None else np.exp(emulator.log_masses(values[None])[0])
    return Realization(
        class_index=class_index,
        knots=np.array(model.partition.space.knots),
        lower=np.array(region.lower),
        upper=np.array(region.upper),
        scores=scores.numpy(),
        probabilities=probabilities.numpy(),
        confidence=0.0 if reject else float(probabilities.max()),
        distance=distance,
        reject_distance=model.calibration.reject_distance,
        reject=reject,
        record=record if isinstance(record, MeasuredRecord) else None,
        sizes=None if model.partition.space.num_curves == 1 else model.partition.space.sizes,
        estimate=estimate,
        emulated_class=None if masses is None else int(masses.argmax()),
        emulated_probabilities=masses,
    )


_EMULATORS: dict[tuple[str, str], EmulatedLikelihood] = {}


def require_emulator(model: TrainedModel) -> dict[str, np.ndarray]:
    """``emulator.npz``'s arrays, without building the emulator; refused where there are none.

    Raises:
        ValueError: the directory holds no ``emulator.npz`` (trained before torchreal wrote
            one): train it again.
    """
    if model.emulator is None:
        raise ValueError(
            f"the model directory {str(model.directory)!r} holds no emulator.npz (trained "
            "before torchreal wrote one): train it again for the emulated decision"
        )
    return model.emulator


def emulated_likelihood(model: str | os.PathLike[str] | TrainedModel) -> EmulatedLikelihood:
    """The emulated Bayes decision of a model directory, built from its ``emulator.npz``.

    Built once per process and model (the last two are kept: each holds its dense set, about
    100 MB at 96 components), in some seconds.

    Raises:
        ValueError: the directory holds no ``emulator.npz`` (trained before torchreal wrote
            one): train it again.
    """
    model = as_model(model)
    arrays = require_emulator(model)
    key = (str(model.directory), model.digest)
    if key not in _EMULATORS:
        while len(_EMULATORS) >= 2:
            _EMULATORS.pop(next(iter(_EMULATORS)))
        _EMULATORS[key] = EmulatedLikelihood.from_arrays(model.partition, arrays)
    return _EMULATORS[key]


def plot_realization(
    realization: Realization,
    response: ArrayLike,
    path: str | os.PathLike[str],
    *,
    partition: Partition | None = None,
    dt: float = 0.01,
    x_label: str | Sequence[str] | None = None,
    x_scale: float | Sequence[float] | None = None,
    y_label: str | Sequence[str] | None = None,
    response_label: str | None = None,
    curve: Curve | Sequence[Curve] | None = None,
    curve_label: str = "fitted curve",
    fitted: ArrayLike | None = None,
    damping_ratio: tuple[ArrayLike, ArrayLike, ArrayLike, ArrayLike] | None = None,
    amplitude_label: str | None = None,
    damping_ratio_title: str = "equivalent damping ratio of the dominant mode",
    frequency: tuple[ArrayLike, ArrayLike, ArrayLike, ArrayLike] | None = None,
    notes: str | None = None,
    amplitude_scale: float | None = None,
    structure: Structure | None = None,
) -> Path:
    """Draw the response over time and its class's band of damping curves; save a PNG.

    Left: the response ``(T,)`` against time (sample k at ``k dt`` s). Right: the band of the
    class, the piecewise-linear curves between the one through ``lower`` and the one through
    ``upper`` at the knots, inside the admissible region of ``partition.space`` (grey) when a
    partition is given. An unknown of several curves gets one such panel per curve, and the
    labels, scales and ``curve`` are then one per curve.

    Args:
        realization: the answer of :func:`realize`.
        response: ``(T,)`` the response realized.
        path: where to write the figure.
        partition: the model's partition, for the admissible region; optional.
        dt: the response's sampling interval, s.
        x_label: the rate axis' label; default ``structure``'s
            (:meth:`~torchreal.sim.Structure.axis_labels`), or "rate" without one.
        x_scale: factor from the knots' unit to the rate axis' unit; default ``structure``'s,
            or 1.
        y_label: the unknown's axis label (with its unit); default ``structure``'s, or
            "f(rate)".
        response_label: the response axis' label (with its unit); default ``structure``'s
            (:attr:`~torchreal.sim.Structure.response_label`), or "response" without one.
        curve: ``(rates (M,), estimate (M,), lower (M,), upper (M,))``, a fitted curve and its
            band (rates in rad/s) drawn over the class's band, such as
            :meth:`torchreal.inference.Refinement.curve` gives.
        curve_label: the legend's name for it.
        fitted: ``(T,)`` the refined simulation (the structure simulated with the fitted
            values): a second row then overlays it on the response with both envelopes (the
            magnitude of the analytic signal, ``scipy.signal.hilbert``) and draws the
            residual, response minus simulation.
        damping_ratio: ``(amplitudes (M,), estimate (M,), lower (M,), upper (M,))``, the
            equivalent damping ratio (a fraction, drawn in per cent) against amplitude and its
            band (amplitudes in rad/s, scaled by ``x_scale``), such as
            :func:`torchreal.inference.amplitude.equivalent_mode` gives: drawn in the second
            row's right panel, on a logarithmic amplitude axis.
        amplitude_label: its abscissa's label; default ``x_label``'s "amplitude".
        damping_ratio_title: that panel's title (name the mode and its frequency).
        frequency: ``(amplitudes (M,), estimate (M,), lower (M,), upper (M,))``, the mode's
            frequency (Hz) against amplitude and its band, drawn on the same panel against a
            second axis (a stiffness curve's: ``EquivalentMode.frequency``).
        notes: a line under the residual panel's title (the fitted nuisances).
        amplitude_scale: the amplitudes' factor to their axis' unit; default the first
            curve's ``x_scale``.
        structure: the structure realized, whose joints and units label the axes the
            arguments above leave unset (the station's: gimbal rate in mrad/s).

    Returns:
        Path: ``path``.
    """
    y = np.asarray(response, dtype=np.float64).ravel()
    if partition is not None:
        space = partition.space
    else:
        space = PiecewiseLinearSpace(
            realization.knots, realization.lower, realization.upper, sizes=realization.sizes
        )
    count = space.num_curves
    given = [
        structure.axis_labels(None if count == 1 else index)
        if structure is not None
        else ("rate", 1.0, "f(rate)")
        for index in range(count)
    ]
    if response_label is None:
        response_label = "response" if structure is None else structure.response_label
    x_labels = per_curve(x_label, [g[0] for g in given])
    x_scales = per_curve(x_scale, [g[1] for g in given])
    y_labels = per_curve(y_label, [g[2] for g in given])
    curves: list[Curve | None]
    if curve is None:
        curves = [None] * count
    elif count == 1 and len(curve) == 4 and np.ndim(curve[0]) == 1:  # type: ignore[arg-type]
        curves = [curve]  # type: ignore[list-item]
    else:
        curves = list(curve)  # type: ignore[arg-type]
    for name, given in (("x_label", x_labels), ("x_scale", x_scales), ("y_label", y_labels)):
        if len(given) != count:
            raise ValueError(f"{name} must give one entry per curve ({count}), received {given}")
    if len(curves) != count:
        raise ValueError(f"curve must give one fit per curve ({count}), received {len(curves)}")
    second_row = fitted is not None or damping_ratio is not None
    fig, axes = subplots(
        2 if second_row else 1,
        1 + count,
        figsize=(5.5 * (1 + count), 7.4 if second_row else 3.8),
        squeeze=False,
    )
    left, lower_row = axes[0, 0], (axes[1] if second_row else None)
    time = dt * np.arange(y.size, dtype=np.float64)
    left.plot(time, y, lw=0.6, color="C0", label="record")
    left.set(xlabel="time (s)", ylabel=response_label, title="measured response")
    if lower_row is not None:
        for ax in lower_row[2:]:
            ax.set_axis_off()
        _draw_second_row(
            lower_row[:2],
            left,
            time,
            y,
            fitted=fitted,
            damping_ratio=damping_ratio,
            response_label=response_label,
            amplitude_label=amplitude_label or f"{x_labels[0]} amplitude",
            x_scale=x_scales[0] if amplitude_scale is None else amplitude_scale,
            title=damping_ratio_title,
            frequency=frequency,
            notes=notes,
        )
    verdict = "REJECTED: fits no class well" if realization.reject else "accepted"
    for index, part in enumerate(space.segments):
        right, scale = axes[0, 1 + index], x_scales[index]
        knots = space.knots[part]
        rates = np.linspace(0.0, 1.05 * knots[-1], 200)
        if partition is not None:
            bounds = (
                space.curve(space.lower, rates, index=index),
                space.curve(space.upper, rates, index=index),
            )
            right.fill_between(scale * rates, *bounds, color="0.9", label="admissible region")
            for bound in bounds:
                right.plot(scale * rates, bound, color="0.5", lw=0.8, ls="--")
        low = space.curve(realization.lower, rates, index=index)
        high = space.curve(realization.upper, rates, index=index)
        right.fill_between(scale * rates, low, high, color="C1", alpha=0.6, label="class band")
        right.plot(scale * knots, realization.lower[part], "v", color="C3", ms=4)
        right.plot(scale * knots, realization.upper[part], "^", color="C3", ms=4)
        fit = curves[index]
        if fit is not None:
            at, estimate, lowest, highest = (np.asarray(c, dtype=np.float64) for c in fit)
            right.fill_between(
                scale * at, lowest, highest, color="C0", alpha=0.35, label=f"{curve_label}, band"
            )
            right.plot(scale * at, estimate, color="C0", lw=1.5, label=curve_label)
        right.set(
            xlabel=x_labels[index],
            ylabel=y_labels[index],
            title=(
                f"class {realization.class_index} of {realization.num_classes}, "
                f"confidence {realization.confidence:.2f} ({verdict})"
            ),
        )
        right.title.set_fontsize(9)
        right.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def _draw_second_row(
    row: Any,
    top: Any,
    time: NDArray[np.float64],
    record: NDArray[np.float64],
    *,
    fitted: ArrayLike | None,
    damping_ratio: tuple[ArrayLike, ArrayLike, ArrayLike, ArrayLike] | None,
    response_label: str,
    amplitude_label: str,
    x_scale: float,
    title: str,
    frequency: tuple[ArrayLike, ArrayLike, ArrayLike, ArrayLike] | None = None,
    notes: str | None = None,
) -> None:
    """The refined simulation over the record, the residual and the damping ratio's panel."""
    residual, ratio = row
    if fitted is not None:
        simulated = np.asarray(fitted, dtype=np.float64).ravel()
        if simulated.shape != record.shape:
            raise ValueError(
                f"fitted must have the record's shape {record.shape}, received {simulated.shape}"
            )
        top.plot(time, simulated, lw=0.6, color="C1", label="refined simulation")
        for series, color, name in ((record, "C0", "record"), (simulated, "C1", "simulation")):
            envelope = np.abs(hilbert(series - series.mean())) + series.mean()
            top.plot(time, envelope, lw=1.0, ls="--", color=color, label=f"{name} envelope")
        top.legend(loc="upper right", fontsize=7)
        misfit = record - simulated
        residual.plot(time, misfit, lw=0.6, color="C3")
        rms = float(np.sqrt(np.mean(misfit**2)))
        residual.set(
            xlabel="time (s)",
            ylabel=response_label,
            title=f"residual, record - simulation (rms {rms:.3g})"
            + ("" if notes is None else f"\n{notes}"),
        )
    else:
        residual.set_axis_off()
    if damping_ratio is not None:
        at, estimate, lowest, highest = (np.asarray(c, dtype=np.float64) for c in damping_ratio)
        ratio.fill_between(
            x_scale * at, 100 * lowest, 100 * highest, color="C0", alpha=0.35, label="band"
        )
        ratio.plot(x_scale * at, 100 * estimate, color="C0", lw=1.5, label="fitted curve")
        ratio.set_xscale("log")
        ratio.set(xlabel=amplitude_label, ylabel="damping ratio (%)", title=title)
        ratio.title.set_fontsize(9)
        ratio.legend(loc="upper left", fontsize=8)
        if frequency is not None:
            at, estimate, lowest, highest = (np.asarray(c, dtype=np.float64) for c in frequency)
            hertz = ratio.twinx()
            hertz.fill_between(x_scale * at, lowest, highest, color="C2", alpha=0.3)
            hertz.plot(x_scale * at, estimate, color="C2", lw=1.5, label="frequency")
            hertz.set_ylabel("frequency (Hz)", color="C2")
            hertz.legend(loc="upper right", fontsize=8)
    else:
        ratio.set_axis_off()
