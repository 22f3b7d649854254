"""The first stage trained for measured records: the noisy copies carry the nuisances."""

import functools
import json

import numpy as np
import pytest
import torch

from tests._torch_threads import _one_thread  # noqa: F401
from torchreal.data import SimulatedResponses
from torchreal.data.augment import RecordAugmentation, stiffness_scales
from torchreal.features import LogPowerDecay, log_power_features
from torchreal.lightning import RealizationModule
from torchreal.patterns import dichotomy
from torchreal.sim import StructureDescription, default_window
from torchreal.training import TrainingOptions, fit_variants
from torchreal.training.protocol import stiffness_augmented
from torchreal.training.variants import training_noise


@pytest.fixture(scope="module", params=["station", "appendage"])
def designed(request):
    config = {request.param: {"duration": 8.0 if request.param == "station" else 10.0}}
    structure = StructureDescription.from_config(config).build(nthread=1)
    window = default_window(structure)
    classes = dichotomy(
        structure.parameter_space,
        structure.simulate,
        features=functools.partial(log_power_features, dt=structure.dt, window=window),
        samples_per_region=16,
        max_regions=4,
        seed=0,
    )
    test = structure.parameter_space.sample(96, np.random.default_rng(1))
    return {
        "structure": structure,
        "window": window,
        "x": torch.from_numpy(classes.responses).float(),
        "y": torch.from_numpy(classes.labels),
        "classes": classes,
        "test": torch.from_numpy(np.atleast_2d(structure.simulate(test))).float(),
        "truth": torch.from_numpy(classes.partition.classify(test)),
    }


def _first_stage(designed, responses, labels, noise):
    """The noise-aware first stage of the designed classes, fit on ``responses``."""
    structure = designed["structure"]
    return fit_variants(
        responses,
        labels,
        designed["classes"].num_classes,
        noise=noise,
        features=LogPowerDecay(dt=structure.dt, window=designed["window"]),
        exemplars_per_class=2,
        copies=4,
    )["noise_aware"].eval()


def test_copies_with_a_gain_teach_the_first_stage_to_look_past_it(designed):
    structure, x = designed["structure"], designed["x"]
    rms = float(x.pow(2).mean().sqrt())
    test = designed["test"]
    gained = RecordAugmentation(dt=structure.dt, gain=1.1)(test)
    changed = {}
    for name, augment in (("plain", None), ("augmented", {"gain": [0.85, 1.15]})):
        noise = training_noise(rms, augment=augment, dt=structure.dt)
        classifier = _first_stage(designed, x, designed["y"], noise)
        with torch.no_grad():
            changed[name] = float((classifier(gained) != classifier(test)).float().mean())
    # A gain 10 % off moves every log-power feature by 0.19: the plain projection reads it as
    # another class on many records (measured: 50 % on the station, 15 % on the appendage),
    # the augmented one on few (2 and 3 %).
    assert changed["augmented"] <= 0.5 * changed["plain"], changed


def test_the_ranges_are_checked_by_name_and_recorded():
    with pytest.raises(ValueError, match=r"model.augment.gain must be positive"):
        RealizationModule(augment={"gain": [0.0, 1.1]})
    with pytest.raises(ValueError, match=r"model.augment has unknown keys \['mass'\]"):
        RealizationModule(augment={"mass": [0.98, 1.02]})
    with pytest.raises(ValueError, match=r"model.augment.stiffness must be positive"):
        RealizationModule(augment={"stiffness": [0.0, 1.02]})
    module = RealizationModule(augment={"gain": [0.9, 1.1], "shift": [0.0, 0.1]})
    protocol = module.settings.protocol()
    assert protocol["augment"] == {
        "gain": [0.9, 1.1],
        "offset": [0.0, 0.0],
        "shift": [0.0, 0.1],
        "frequency": [1.0, 1.0],
        "stiffness": [1.0, 1.0],
    }
    assert json.loads(json.dumps(protocol)) == protocol
    assert TrainingOptions().protocol()["augment"] is None
    with pytest.raises(ValueError, match="augment needs dt"):
        training_noise(1.0, augment={"gain": [0.9, 1.1]})


def test_copies_simulated_with_stiffer_springs_teach_it_to_look_past_them(designed):
    structure, x = designed["structure"], designed["x"]
    rms = float(x.pow(2).mean().sqrt())
    test = designed["test"]
    patterns = structure.parameter_space.sample(96, np.random.default_rng(1))
    stiffer = structure.perturbed(stiffness=1.05)
    off = torch.from_numpy(np.atleast_2d(stiffer.simulate(patterns))).float()
    train = SimulatedResponses(structure, designed["classes"])
    scales = stiffness_scales({"stiffness": [0.95, 1.05]})
    assert scales == (0.95, 1.05)
    augmented = stiffness_augmented(train, scales)
    assert len(augmented) == 3 * len(train)
    torch.testing.assert_close(augmented.clean[: len(train)], train.clean)
    assert torch.equal(augmented.labels, train.labels.repeat(3))
    changed = {}
    for name, data in (("plain", train), ("augmented", augmented)):
        classifier = _first_stage(designed, data.clean, data.labels, training_noise(rms))
        with torch.no_grad():
            changed[name] = float((classifier(off) != classifier(test)).float().mean())
    # Springs 5 % stiff change the plain first stage's class on 24 % of the station's records
    # and 11.5 % of the appendage's; trained also on the patterns simulated with the springs
    # 5 % softer and stiffer, on 19 and 6 %. The log-power decay is phase-blind, so a
    # stiffness error moves it little: the gain is modest, and refine's stiffness nuisance
    # is what absorbs the error (tests/inference/test_model_error.py).
    assert changed["augmented"] < changed["plain"], changed
