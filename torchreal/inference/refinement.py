r"""Realize the damping curve, not only its class: the simulator in the loop.

The classifier answers with a class, a band of curves. :func:`refine` starts from the centre of
that class and fits the knot values themselves, with the structure rebuilt from the model
directory in the loop: a bounded Levenberg-Marquardt least-squares fit
(:func:`mujoco.minimize.least_squares`) of the weighted residual

.. math::
    r(\theta) = w \odot (x(\theta) - y),

with y the record, :math:`x(\theta)` the simulated response and w the noise model's weights
(white noise: one weight; proportional noise: the inverse of the record's moving rms). The
parameters are the knot values scaled to the unit box, and a finite-difference Jacobian is one
batched simulation of K patterns. At the solution :math:`\hat\theta` the noise variance is
estimated from the residual, :math:`s^2 = |r|^2 / (T - K)`, and the posterior of the knot values
is the Laplace approximation :math:`N(\hat\theta, s^2 (J^T J)^{-1})` truncated to the space
(:mod:`torchreal.inference.posterior`): its quantiles are the band, its mass in each region the
class probabilities.

A record the model cannot explain (another structure, a clipped record) leaves a residual far
above the noise. The noise level is measured independently of the fit, from the record's
spectrum away from the fitted response's modes, and the residual's ratio to it is the misfit
statistic (:mod:`torchreal.evaluation.misfit`); a ratio above the threshold set from the
model's own simulations for a 1 % false-alarm rate (``calibration.json``) flags a misfit.

An unknown that holds a stiffness moves the structure's frequencies, and a time series is a
poor objective for a frequency: a start 1 % off in frequency is half a cycle out after fifty,
where the residual has local minima at every cycle slipped. Its time-domain fit therefore
lengthens the fitted window in stages (:func:`horizons`): from eight periods of the dominant
mode (four feature windows), doubling, to the whole record, each stage starting from the
last's estimate, so that the frequency is pinned before the phase error could grow.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import torch
from mujoco import minimize
from numpy.typing import ArrayLike, NDArray
from scipy import stats

from torchreal.data.noise import local_rms
from torchreal.evaluation.misfit import (
    MISFIT_FALSE_ALARM,
    misfit_ratio,
    noise_weights,
    spectral_noise_std,
)
from torchreal.evaluation.misfit import misfit_threshold as measure_threshold
from torchreal.inference.measured import Detrend, MeasuredRecord, Release
from torchreal.inference.nuisance import (
    NUISANCES,
    SIMULATED,
    STIFFNESS_BOUNDS,
    FittedNuisances,
    RecordModel,
    nuisance_names,
)
from torchreal.inference.posterior import TruncatedGaussian, laplace_covariance, shortest_interval
from torchreal.inference.realization import Realization, Response, as_record, realize
from torchreal.model import TrainedModel, as_model
from torchreal.patterns import Partition, PiecewiseLinearSpace
from torchreal.sim import Structure, default_window

__all__ = ["Refinement", "calibrated_threshold", "default_budget", "refine"]

NoiseModel = Literal["white", "proportional"]
Objective = Literal["time", "envelope"]
# Forward-difference step in the unit box: far above the simulator's rounding (its responses
# are deterministic to the last bit) and small beside the curvature of the response.
_STEP = 1e-5
# Levenberg-Marquardt's regulariser grows by this factor per rejected trial step. A trial step
# is a simulation here, and from no regularisation mujoco.minimize's own 10**0.1 took about 70
# of them to reach the 10**1.4 that a start far along a weakly identified knot needed: on 96
# records each, the suite's beam ran out of its 60 simulations on 5, the slider and the
# pendulum on 1; at 10**0.5 every fit converged, in 52 at most, and the mean is the same or
# lower (benchmarks/refine_regulariser.py, results/refine_regulariser.json).
MU_FACTOR = 10.0**0.5


class _Budget(Exception):
    """The fit has used its simulations."""


@dataclass(frozen=True)
class Refinement:
    """The fitted damping curve with its band, and the classes it falls in.

    Attributes:
        knots: (K,) the knot abscissae.
        values: (K,) the fitted values of the unknown at the knots (N m for a torque).
        covariance: (K, K) the Laplace covariance :math:`s^2 (J^T J)^{-1}` at the solution
            (the posterior adds the solver's tolerance to it, see ``tolerance``).
        class_probabilities: (C,) the posterior mass of each class, the Laplace posterior
            truncated to the space, under a uniform prior.
        class_index: the class of largest posterior mass.
        noise_std: the noise level estimated from the residual: the std in the response's
            unit (white noise) or the fraction of the local rms (proportional noise).
        simulations: the simulations the fit used.
        seconds: its wall time.
        converged: the fit stopped because its steps became small (``tolerance``), not because
            it spent its simulation budget; a fit that did not converge is no verdict on the
            model (``misfit`` is then False): give it a larger ``max_simulations``.
        misfit: the fit converged with a residual far above the record's noise level: the
            model does not explain this record, and its class and band should not be trusted.
        misfit_ratio: rms of the residual over the noise level measured apart from the fit
            (about 1 for a record the model explains; :mod:`torchreal.evaluation.misfit`).
        initial: the classifier's answer the fit started from.
        posterior: the truncated Laplace posterior (samples).
        partition: the pattern classes.
    """

    knots: NDArray[np.float64]
    values: NDArray[np.float64]
    covariance: NDArray[np.float64]
    class_probabilities: NDArray[np.float64]
    class_index: int
    noise_std: float
    simulations: int
    seconds: float
    converged: bool
    misfit: bool
    misfit_ratio: float
    initial: Realization
    posterior: TruncatedGaussian
    partition: Partition
    misfit_threshold: float = math.inf
    """The ratio above which a converged fit is a misfit (the model's calibrated one)."""
    nuisance: FittedNuisances | None = None
    """The record's nuisances fitted with the knot values (``refine(..., nuisance=True)``)."""
    objective: str = "time"
    """What was fitted: ``"time"`` (the time series) or ``"envelope"`` (its log-envelope)."""
    sizes: tuple[int, ...] | None = None
    """The knots of each curve of an unknown of several, in order; None for one curve."""

    @property
    def space(self) -> PiecewiseLinearSpace:
        """The fitted knots as a space, between the bounds the posterior is truncated to."""
        lower, upper = self.posterior.lower, self.posterior.upper
        return PiecewiseLinearSpace(self.knots, lower, upper, sizes=self.sizes)

    def fitted_structure(self, structure: Structure) -> Structure:
        """``structure`` (the one fitted on) at the fitted release amplitude and stiffness.

        :meth:`FittedNuisances.perturb`; ``structure`` itself where neither was fitted.
        """
        return structure if self.nuisance is None else self.nuisance.perturb(structure)

    def band(self, level: float = 0.9) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The ``level`` band of each knot value, ``(lower (K,), upper (K,))``.

        The shortest interval holding ``level`` of the posterior's marginal: central for a
        knot well inside its range, one-sided (from the bound) for one estimated on a bound.
        """
        return self.posterior.band(level)

    def curve(
        self, rates: ArrayLike, level: float = 0.9, *, index: int | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The fitted curve at ``rates`` (M,) and its pointwise ``level`` band, each (M,).

        The band at each rate is the shortest interval holding ``level`` of the posterior's
        curves there (see :meth:`band`).

        Args:
            rates: (M,) abscissae, the curve's unit.
            level: the band's probability.
            index: which curve, for an unknown of several (required there).
        """
        space = self.space
        rates = np.asarray(rates, dtype=np.float64)
        curves = space.curve(self.posterior.samples, rates, index=index)
        lower, upper = shortest_interval(curves, level)
        return space.curve(self.values, rates, index=index), lower, upper

    def to_dict(self, level: float = 0.9) -> dict[str, Any]:
        """JSON-ready fields (``torchreal realize --refine --json``'s ``refined``)."""
        lower, upper = self.band(level)
        region = self.partition.regions[self.class_index]
        return {
            "class_index": self.class_index,
            "class_lower": region.lower.tolist(),
            "class_upper": region.upper.tolist(),
            "probabilities": self.class_probabilities.tolist(),
            "knots": self.knots.tolist(),
            "estimate": self.values.tolist(),
            "lower": lower.tolist(),
            "upper": upper.tolist(),
            "level": level,
            "noise_std": self.noise_std,
            "simulations": self.simulations,
            "seconds": self.seconds,
            "converged": self.converged,
            "misfit": self.misfit,
            "misfit_ratio": self.misfit_ratio,
            "misfit_threshold": self.misfit_threshold,
            "nuisance": None if self.nuisance is None else self.nuisance.to_dict(level),
            "objective": self.objective,
            **({} if self.sizes is None else {"sizes": list(self.sizes)}),
        }


def envelope_window(model: TrainedModel, structure: Structure) -> int:
    """The proportional weights' moving-rms window, samples: the model's feature window.

    ``round(window / dt)`` with the ``window`` the manifest records (the features', and so the
    proportional noise's the model was evaluated with). A directory written before the
    manifest kept the features' options gets two periods of the structure's dominant mode
    (:func:`~torchreal.sim.default_window`), the window its features were given (the
    station's, whose features then had no other).
    """
    window = model.feature_options.get("window")
    if window is None:
        window = default_window(structure)
    return max(1, round(float(window) / model.dt))


def calibrated_threshold(model: TrainedModel, structure: Structure) -> float:
    """The misfit threshold of a model: the one its calibration records, at a 1 % false alarm.

    A directory written before the calibration recorded one gets it measured as the training
    job measures it (:func:`~torchreal.evaluation.misfit.misfit_threshold`), on the responses
    of its class centres: C simulations.
    """
    recorded = model.calibration.misfit_threshold
    if recorded is not None:
        return recorded
    centres = np.stack([region.centre for region in model.partition.regions])
    values = model.partition.space.resample(centres, structure.parameter_space)
    clean = np.atleast_2d(structure.simulate(values))
    return measure_threshold(
        clean, window_samples=envelope_window(model, structure), false_alarm=MISFIT_FALSE_ALARM
    )


class _Envelope:
    r"""The phase-insensitive objective: the log of the moving rms, one point per window.

    With the record's white-noise std s and a window of W samples, the log of a moving rms e
    has std about :math:`s / (e \sqrt W)` (the power's cross term), so each point is weighted
    by :math:`e \sqrt W / s`; points one window apart do not overlap and are independent. Only
    the points where the record's moving rms exceeds 3 s enter (the decay above its noise), and
    the model's moving rms there is :math:`\sqrt{e_x^2 + s^2}` (the noise's power added).
    """

    def __init__(self, record: NDArray[np.float64], window: int, noise: float) -> None:
        self.window = max(2, int(window))
        envelope = self.envelope(record[None])[0]
        noise = max(noise, 1e-9 * math.sqrt(float(np.mean(record**2))))
        centres = np.arange(self.window // 2, record.size - self.window // 2, self.window)
        self.points = centres[envelope[centres] > 3.0 * noise]
        self.target = np.log(envelope[self.points])
        self.weights = envelope[self.points] * math.sqrt(self.window) / noise
        self.noise = noise

    def envelope(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """(k, T) responses -> (k, T) their moving rms over the window."""
        return np.asarray(local_rms(torch.from_numpy(np.ascontiguousarray(x)), self.window))

    def residual(self, simulated: NDArray[np.float64]) -> NDArray[np.float64]:
        """(k, T) responses -> (k, n) weighted log-envelope residuals at the points."""
        envelope = self.envelope(simulated)[:, self.points]
        # The record's moving rms holds the noise's power too: the model's is sqrt(e^2 + s^2),
        # which also keeps the logarithm of a response that decayed away finite.
        return (0.5 * np.log(envelope**2 + self.noise**2) - self.target) * self.weights


class _Problem:
    """The weighted residual in the unit box, counting simulations within a budget.

    The box holds the K knot values and, with a record model, its M nuisances after them;
    points that differ in their nuisances only share one simulation.
    """

    def __init__(
        self,
        structure: Structure,
        record: NDArray[np.float64],
        weights: NDArray[np.float64],
        lower: NDArray[np.float64],
        upper: NDArray[np.float64],
        budget: int,
        executor: object | None = None,
        record_model: RecordModel | None = None,
        envelope: _Envelope | None = None,
        stiffness_joints: tuple[str, ...] | None = None,
    ) -> None:
        self.structure, self.record, self.weights = structure, record, weights
        self.envelope = envelope
        self.executor = executor
        self.lower, self.width = lower, upper - lower
        self.record_model = record_model
        if record_model is not None:
            self.weights = weights * record_model.valid
        # The amplitude and stiffness a pattern is simulated at, when those are fitted.
        self.perturbs = record_model is not None and any(
            name in SIMULATED for name in record_model.names
        )
        self.stiffness_joints = stiffness_joints
        self._twins: dict[tuple[float, float], Structure] = {}
        self.budget, self.simulations = budget, 0
        self.best: tuple[float, NDArray[np.float64], NDArray[np.float64]] | None = None
        self.jacobian: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        self._last: dict[bytes, NDArray[np.float64]] = {}
        # The time-domain fit's window, samples from the start (None: the whole record).
        self.horizon: int | None = None

    @property
    def dim(self) -> int:
        """K + M."""
        extra = 0 if self.record_model is None else self.record_model.num_parameters
        return int(self.width.size) + extra

    def theta(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """(..., K + M) or (..., K) unit-box points -> (..., K) knot values."""
        return self.lower + np.clip(z[..., : self.width.size], 0.0, 1.0) * self.width

    def nuisances(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """(..., K + M) unit-box points -> (..., M) nuisance values."""
        assert self.record_model is not None
        low, high = self.record_model.lower, self.record_model.upper
        return low + np.clip(z[..., self.width.size :], 0.0, 1.0) * (high - low)

    def simulate(
        self, thetas: NDArray[np.float64], perturbations: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """(k, K) knot values -> (k, T) responses, each distinct pattern simulated once.

        ``perturbations`` (k, 2): the release amplitude and stiffness scale each is simulated
        at (:meth:`~torchreal.sim.Structure.perturbed`); default the structure as built.
        """
        thetas = np.atleast_2d(thetas)
        if perturbations is None:
            perturbations = np.ones((thetas.shape[0], 2))
        rows = np.concatenate([thetas, perturbations], axis=1)
        unique, inverse = np.unique(rows, axis=0, return_inverse=True)
        keys = [row.tobytes() for row in unique]
        new = [n for n, key in enumerate(keys) if key not in self._last]
        if self.simulations + len(new) > self.budget:
            raise _Budget
        fresh: dict[bytes, NDArray[np.float64]] = {}
        if new:
            self.simulations += len(new)
            width = thetas.shape[1]
            groups: dict[tuple[float, float], list[int]] = {}
            for n in new:
                at = (float(unique[n, width]), float(unique[n, width + 1]))
                groups.setdefault(at, []).append(n)
            for (amplitude, stiffness), members in groups.items():
                structure = self._structure(amplitude, stiffness)
                simulated = np.atleast_2d(
                    structure.simulate(unique[members, :width], executor=self.executor)
                )
                fresh |= {keys[n]: row for n, row in zip(members, simulated, strict=True)}
            # The last batch's patterns, for the nuisances' columns of the next Jacobian.
            self._last = fresh | {key: self._last[key] for key in keys if key in self._last}
        return np.stack([self._last[keys[n]] for n in np.asarray(inverse).reshape(-1)])

    def _structure(self, amplitude: float, stiffness: float) -> Structure:
        """The structure at a release amplitude and stiffness scale (the last few kept)."""
        if amplitude == 1.0 and stiffness == 1.0:
            return self.structure
        key = (amplitude, stiffness)
        if key not in self._twins:
            if len(self._twins) >= 4:  # a Jacobian needs the base and one step of each
                oldest = next(iter(self._twins))
                self._twins.pop(oldest).close()
            self._twins[key] = self.structure.perturbed(
                release=amplitude, stiffness=stiffness, joints=self.stiffness_joints
            )
        return self._twins[key]

    def close(self) -> None:
        """Release the perturbed structures' rollout buffers."""
        for twin in self._twins.values():
            twin.close()
        self._twins.clear()

    def residual(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """(K + M, k) points in the unit box -> (T, k) weighted residuals (n, k: envelope)."""
        z = np.asarray(z, dtype=np.float64).reshape(self.dim, -1)
        perturbations = None
        if self.perturbs:
            assert self.record_model is not None
            perturbations = np.array([self.record_model.simulated(v) for v in self.nuisances(z.T)])
        simulated = self.simulate(self.theta(z.T), perturbations)
        if self.record_model is not None:
            values = self.nuisances(z.T)
            simulated = np.stack(
                [self.record_model.apply(x, v) for x, v in zip(simulated, values, strict=True)]
            )
        if self.envelope is not None:
            residuals = self.envelope.residual(simulated).T
        else:
            weights = self.weights
            if self.horizon is not None:
                weights = np.where(np.arange(weights.size) < self.horizon, weights, 0.0)
            residuals = ((simulated - self.record) * weights).T
        for column in range(z.shape[1]):
            objective = float(residuals[:, column] @ residuals[:, column])
            if self.best is None or objective < self.best[0]:
                self.best = (objective, z[:, column].copy(), residuals[:, column].copy())
        return residuals

    def fit(self, z0: NDArray[np.float64], tolerance: float, report: io.StringIO | None) -> None:
        """Bounded Levenberg-Marquardt from ``z0`` until it settles or the budget ends.

        At the budget's end the best point so far stands (:attr:`best`); ``report`` gets the
        solver's final line (None: silent).
        """
        with contextlib.suppress(_Budget):
            minimize.least_squares(
                z0,
                self.residual,
                bounds=[np.zeros_like(z0), np.ones_like(z0)],
                jacobian=self.fd_jacobian,
                mu_factor=MU_FACTOR,
                xtol=tolerance,
                gtol=1e-10,
                max_iter=self.budget,
                verbose=minimize.Verbosity.SILENT if report is None else minimize.Verbosity.FINAL,
                output=report,
            )

    def fd_jacobian(self, z: NDArray[np.float64], r: NDArray[np.float64]) -> NDArray[np.float64]:
        """Forward differences, each step taken into the box; the K patterns in one batch."""
        z = z.reshape(-1, 1)
        steps = np.where(z[:, 0] > 0.5, -_STEP, _STEP)
        shifted = z + np.diag(steps)
        jac = (self.residual(shifted) - r.reshape(-1, 1)) / steps
        self.jacobian = (z[:, 0].copy(), jac)
        return jac


def _staged_start(
    problem: _Problem, z0: NDArray[np.float64], stages: list[int], tolerance: float
) -> NDArray[np.float64]:
    """Fit on each window of ``stages`` in turn from ``z0``; the last stage's estimate.

    The stages together may spend half of the budget left, in equal shares, so that the whole
    record's fit keeps at least the other half; a stage that runs out of its share returns its
    best point so far (and leaves what it did not spend to the next).
    """
    budget = problem.budget
    share = (budget - problem.simulations) // 2
    first = problem.simulations
    for number, horizon in enumerate(stages, start=1):
        problem.horizon, problem.best = horizon, None
        problem.budget = first + share * number // len(stages)
        problem.fit(z0, tolerance, None)
        if problem.best is not None:
            z0 = problem.best[1]
    # The whole record's fit starts afresh: its best point, and the Jacobian its covariance
    # takes, are its own (a stage's Jacobian is zero past its window).
    problem.horizon, problem.best, problem.jacobian, problem.budget = None, None, None, budget
    return z0


def _settled(report: str) -> bool:
    """Whether the solver's final report says a small step or gradient stopped it.

    ``mujoco.minimize.least_squares`` returns no status; its final line names it. A fit that
    ran out of iterations or of budget (no report), found no reduction or could not factorise
    has not settled.
    """
    messages = getattr(minimize, "_STATUS_MESSAGE", {})
    settled = [
        messages.get(minimize.Status.DX_TOL, "norm(dx) < tol."),
        messages.get(minimize.Status.G_TOL, "norm(gradient) < tol."),
    ]
    return any(f": {message}" in report for message in settled)


def _model_error_group(model: TrainedModel) -> tuple[tuple[str, ...] | None, tuple[float, float]]:
    """The model-error group its config names, ``(joints or None, stiffness bounds)``.

    ``data.structure.model_error: {stiffness: [JOINT, ...], bounds: [low, high]}``; None
    where it names none (a stiffness nuisance then scales every joint with a spring).
    """
    group = model.structure.model_error
    if group is None:
        return None, STIFFNESS_BOUNDS
    return group


def _nuisances(nuisance: bool | Sequence[str], model: TrainedModel) -> tuple[str, ...]:
    """The nuisances ``refine(nuisance=...)`` fits, in their vector's order; () for none."""
    if isinstance(nuisance, bool | np.bool_):
        if not nuisance:
            return ()
        if model.structure.model_error is None:
            return NUISANCES
        return nuisance_names(["gain", "offset", "shift", "stiffness"])
    if isinstance(nuisance, str) or not isinstance(nuisance, Sequence):
        raise TypeError(
            f"nuisance must be True, False or a list of nuisance names, received {nuisance!r}"
        )
    return nuisance_names(nuisance) if len(nuisance) else ()


def _check_stiffness_group(structure: Structure, joints: tuple[str, ...] | None) -> None:
    """Refuse a stiffness nuisance for a structure with no spring to scale."""
    sprung = structure.springs
    if joints is None and not sprung:
        raise ValueError(
            "nuisance 'stiffness' scales the structure's springs, and no joint of it has one "
            "(MuJoCo joint stiffness): fit the frequency scale instead"
        )
    missing = [joint for joint in joints or () if joint not in sprung]
    if missing:
        raise ValueError(f"model_error.stiffness: {missing} have no spring (stiffness 0) to scale")


def horizons(num_samples: int, feature_window: int) -> list[int]:
    """The windows, samples from the start, a staged time-domain fit fits before the record.

    Four feature windows (eight periods of the dominant mode by default), doubling while
    shorter than the record; the record itself, the last stage, is not listed.

    Example:
        >>> horizons(5000, 200)
        [800, 1600, 3200]
    """
    horizon, stages = 4 * max(int(feature_window), 1), []
    while horizon < num_samples:
        stages.append(horizon)
        horizon *= 2
    return stages


def default_budget(num_knots: int, *, staged: bool = False) -> int:
    """The default simulation budget of a fit of ``num_knots`` knot values: 12 (K + 1).

    Twice that for a staged fit (an unknown with a stiffness, :func:`horizons`): its stages
    before the whole record may spend half of it together, the whole record's fit the rest.
    """
    return 12 * (int(num_knots) + 1) * (2 if staged else 1)


def refine(
    response: Response,
    model_dir_or_model: str | os.PathLike[str] | TrainedModel,
    *,
    start: float | None = None,
    stop: float | None = None,
    release: Release = "auto",
    detrend: Detrend = "none",
    source_dt: float | None = None,
    noise: NoiseModel = "white",
    nuisance: bool | Sequence[str] = False,
    objective: Objective = "time",
    max_simulations: int | None = None,
    structure: Structure | None = None,
    knots: ArrayLike | None = None,
    misfit_threshold: float | None = None,
    samples: int = 8000,
    seed: int = 0,
    tolerance: float = 1e-3,
    executor: object | None = None,
) -> Refinement:
    """Fit the knot values of the unknown to a measured response, starting from its class.

    Args:
        response: a ``.csv``/``.npy`` record or the response itself, as for
            :func:`~torchreal.inference.realization.realize`.
        model_dir_or_model: a model directory or a loaded one.
        start: the release, s in the record's time base (see
            :func:`~torchreal.inference.realization.realize`, as are the next three).
        stop: drop the samples after this time, s.
        release: without ``start``, ``"auto"`` or ``"first"``.
        detrend: ``"none"``, ``"offset"`` or ``"linear"``.
        source_dt: the sampling interval of a record without time stamps, s.
        noise: the noise model of the record, ``"white"`` (a fixed std) or
            ``"proportional"`` (a std following the signal's envelope, as in Table 2, its
            moving rms over the model's feature window: ``envelope_window``).
        nuisance: fit the record's nuisances with the knot values
            (:mod:`torchreal.inference.nuisance`): True for its gain, offset, time shift and
            a frequency scale (the stiffness scale of the joints the model's config names as
            its model-error group, ``model_error: {stiffness: [...]}``, in the frequency
            scale's place), or the names to fit, from ``"gain"``, ``"offset"``, ``"shift"``,
            ``"frequency"``, ``"amplitude"`` (the release's) and ``"stiffness"`` (the config's
            group, or every joint with a spring). Their estimates and bands are
            ``Refinement.nuisance``, and the knot values' band and class probabilities are
            the posterior's marginal over them.
        objective: ``"time"``: the weighted time series, as above; ``"envelope"``: the log of
            the moving rms over half the model's feature window (a period of the dominant
            mode by default), one point a window, each weighted by its noise: blind to the
            phase, so a model whose frequency drifts from the record's (a softening joint
            fitted with a linear spring) is fitted on the decay alone. It starts from the
            class centre whose envelope is nearest the record's (C simulations more), and
            its misfit threshold is the chi-square one, ``sqrt(chi2_{0.99}(n - K) / (n - K))``.
        max_simulations: the most simulations the fit may use (the budget's end returns the
            best point found, with ``converged`` False); default ``12 (K + 1)`` for K fitted
            knots (60 for the station's 4: a fit takes about 5 K, ``results/curves.json``),
            twice that for a staged fit of an unknown with a stiffness (:func:`default_budget`).
        structure: the model's structure, if already built (``model.build_structure()``, or
            ``model.structure.build(knots=knots)`` with ``knots``); default rebuilt from the
            directory.
        knots: (K',) fit the curve's values at these knots instead of the model's (more
            knots follow a curve that is not piecewise linear on the model's; the bounds stay
            the structure's curves); for an unknown of several curves, one grid per curve.
            The class probabilities then come from each posterior curve's values at the
            model's knots.
        misfit_threshold: the misfit statistic above which the record is flagged as one the
            model cannot explain; default the model's, set for a 1 % false-alarm rate on its
            own simulations (:func:`calibrated_threshold`).
        samples: draws from the posterior for the band and the class probabilities.
        seed: seed of those draws.
        tolerance: stop when a step changes no knot value by more than this fraction of its
            range; the posterior's spread is at least this much of each range (without noise
            the Laplace spread falls to rounding, while the estimate is known to about this).
        executor: where the fit's batches (a Jacobian's K patterns at a time) are simulated,
            as in :meth:`~torchreal.sim.Structure.simulate`; default this process. To refine
            many records at once, run one refine per record on the workers instead
            (``torchreal realize --refine --scheduler``).

    Returns:
        Refinement: the values, covariance, band, class probabilities and diagnostics.

    Raises:
        ValueError: a bad record (see :func:`~torchreal.inference.realization.realize`) or argument.
    """
    if noise not in ("white", "proportional"):
        raise ValueError(f"noise must be 'white' or 'proportional', received {noise!r}")
    if objective not in ("time", "envelope"):
        raise ValueError(f"objective must be 'time' or 'envelope', received {objective!r}")
    if objective == "envelope" and noise != "white":
        raise ValueError("objective='envelope' weighs its points by a white noise: noise='white'")
    if max_simulations is not None and (
        isinstance(max_simulations, bool)
        or int(max_simulations) != max_simulations
        or max_simulations < 2
    ):
        raise ValueError(f"max_simulations must be an integer >= 2, received {max_simulations!r}")
    began = time.perf_counter()
    model = as_model(model_dir_or_model)
    names = _nuisances(nuisance, model)
    prepared = as_record(
        response,
        model,
        start=start,
        stop=stop,
        release=release,
        detrend=detrend,
        source_dt=source_dt,
    )
    initial = realize(prepared, model)  # checks the record; the first stage
    record = np.asarray(
        prepared.values if isinstance(prepared, MeasuredRecord) else prepared, dtype=np.float64
    )
    if structure is None:
        structure = model.build_structure() if knots is None else model.structure.build(knots=knots)
    space = structure.parameter_space
    if knots is not None:
        if space.num_curves == 1:
            asked = np.asarray(knots, float)
        else:
            grids = list(knots)  # type: ignore[arg-type]
            if len(grids) != space.num_curves:
                raise ValueError(
                    f"knots must give one grid per curve of the unknown ({space.num_curves}), "
                    f"received {len(grids)}"
                )
            asked = np.concatenate([np.asarray(grid, float) for grid in grids])
        if not np.array_equal(structure.knots, asked):
            raise ValueError(f"structure has knots {structure.knots}, not the knots {knots} asked")
    # A stiffness moves the frequencies: its time-domain fit lengthens its window in stages.
    staged = objective == "time" and any(curve.kind == "stiffness" for curve in structure.curves)
    if max_simulations is None:
        max_simulations = default_budget(space.dim, staged=staged)
    # The features' window, samples (two periods of the dominant mode by default): one
    # simulation for a directory that does not record it, so taken once.
    feature_window = (
        envelope_window(model, structure)
        if noise == "proportional" or names or objective == "envelope"
        else 1
    )
    weights = noise_weights(record, noise, feature_window)
    record_model = None
    group, group_bounds = _model_error_group(model)
    if names:
        if "stiffness" in names:
            _check_stiffness_group(structure, group)
        # Half the features' window: a period of the dominant mode (two by default).
        period = 0.5 * feature_window * model.dt
        record_model = RecordModel.for_record(
            record, dt=model.dt, period=period, names=names, stiffness=group_bounds
        )
    problem = _Problem(
        structure,
        record,
        weights,
        space.lower,
        space.upper,
        int(max_simulations),
        executor,
        record_model,
        stiffness_joints=group,
    )
    # The knot values the first stage reads, where it reads them (model.regression); else the
    # centre of its class.
    centre = model.partition.regions[initial.class_index].centre
    if initial.estimate is not None:
        centre = initial.estimate
    start_values = model.partition.space.resample(centre, space)
    z0 = np.clip((start_values - space.lower) / (space.upper - space.lower), 0.0, 1.0)
    if objective == "envelope":
        try:  # the record's noise, read off its spectrum away from the starting curve's modes
            start = problem.simulate(start_values[None])[0]
        except _Budget:
            raise ValueError(f"max_simulations={max_simulations} leaves none for a fit") from None
        # One period of the dominant mode (half the features' window): a moving rms over
        # whole periods is blind to the phase.
        problem.envelope = _Envelope(record, feature_window // 2, spectral_noise_std(record, start))
        needed = 2 * (problem.dim + 1)
        if problem.envelope.points.size < needed:
            raise ValueError(
                f"objective='envelope' needs {needed} windows of the decay above the noise, "
                f"the record gives {problem.envelope.points.size} (windows of "
                f"{problem.envelope.window} samples): fit it with objective='time'"
            )
        # A decay far slower or faster than the record's leaves the log-envelope flat in the
        # knot values: start from the class centre whose envelope is nearest (C simulations).
        centres = np.stack([region.centre for region in model.partition.regions])
        candidates = model.partition.space.resample(centres, space)
        try:
            misfits = problem.envelope.residual(problem.simulate(candidates))
        except _Budget:
            raise ValueError(f"max_simulations={max_simulations} leaves none for a fit") from None
        start_values = candidates[int(np.argmin((misfits**2).sum(axis=1)))]
        z0 = np.clip((start_values - space.lower) / (space.upper - space.lower), 0.0, 1.0)
    if record_model is not None:
        try:  # the gain and offset that carry the starting curve's response onto the record
            first = record_model.initial(problem.simulate(start_values[None])[0], record)
        except _Budget:
            raise ValueError(f"max_simulations={max_simulations} leaves none for a fit") from None
        width = record_model.upper - record_model.lower
        z0 = np.concatenate([z0, (first - record_model.lower) / width])
    if staged:
        try:  # the stages' unit; a structure without a dominant mode is fitted whole
            window = feature_window if feature_window > 1 else envelope_window(model, structure)
        except ValueError:
            window = record.size
        z0 = _staged_start(problem, z0, horizons(record.size, window), tolerance)
    report = io.StringIO()
    problem.fit(z0, tolerance, report)
    converged = _settled(report.getvalue())
    assert problem.best is not None  # the first residual is always evaluated
    _, z, residual = problem.best
    if problem.jacobian is None:
        raise ValueError(f"max_simulations={max_simulations} leaves none for a Jacobian")
    # The Jacobian of the last iterate; the fit stopped because the step from it was small.
    jacobian = problem.jacobian[1]
    widths = space.upper - space.lower
    fitted_samples = record.size
    fitted = None
    if record_model is not None:
        fitted_samples = int(record_model.valid.sum())
        widths = np.concatenate([widths, record_model.upper - record_model.lower])
    if problem.envelope is not None:
        fitted_samples = int(problem.envelope.points.size)
    dof = max(fitted_samples - z.size, 1)
    variance = float(residual @ residual) / dof
    # The Laplace posterior of the whole vector; its knot block is the marginal over the
    # nuisances, and the knot values' band and class probabilities come from it.
    full = laplace_covariance(jacobian, variance, widths)
    covariance = full[: space.dim, : space.dim]
    values = problem.theta(z)
    if record_model is not None:
        fitted = FittedNuisances(
            values=problem.nuisances(z),
            std=np.sqrt(np.diag(full)[space.dim :]),
            lower=record_model.lower,
            upper=record_model.upper,
            names=record_model.names,
            period=record_model.period,
            joints=group,
        )
    # The fit stops once a step moves no value by more than `tolerance` of its range, so the
    # estimate is known to about that much however small the noise: the band keeps that width
    # (it matters without noise, where s^2 (J^T J)^-1 falls to rounding).
    numerical = np.diag((tolerance * (space.upper - space.lower)) ** 2)
    posterior = TruncatedGaussian.draw(
        values, covariance + numerical, space.lower, space.upper, samples=samples, seed=seed
    )
    probabilities = posterior.class_probabilities(model.partition, None if knots is None else space)
    if problem.envelope is not None:
        # The residual is in units of its own noise: its rms is the statistic, chi-distributed.
        ratio = math.sqrt(variance)
        if misfit_threshold is None:
            misfit_threshold = math.sqrt(stats.chi2.ppf(1.0 - MISFIT_FALSE_ALARM, dof) / dof)
        scale = problem.envelope.noise
    else:
        inside = slice(None) if record_model is None else record_model.valid
        ratio = misfit_ratio(
            residual[inside],
            (record * weights)[inside],
            num_parameters=z.size,
            jacobian=jacobian[inside],
            tolerance=tolerance,
        )
        if misfit_threshold is None:
            misfit_threshold = calibrated_threshold(model, structure)
        scale = 1.0 / weights[0] if noise == "white" else 1.0
    problem.close()
    return Refinement(
        knots=np.array(space.knots),
        values=values,
        covariance=covariance,
        class_probabilities=probabilities,
        class_index=int(np.argmax(probabilities)),
        noise_std=math.sqrt(variance) * scale,
        simulations=problem.simulations,
        seconds=time.perf_counter() - began,
        converged=converged,
        misfit=bool(converged and ratio > misfit_threshold),
        misfit_ratio=ratio,
        initial=initial,
        posterior=posterior,
        partition=model.partition,
        misfit_threshold=float(misfit_threshold),
        nuisance=fitted,
        objective=objective,
        sizes=None if space.num_curves == 1 else space.sizes,
    )
