"""The first stage trained for measured records: the noisy copies carry the nuisances."""

import functools
import json

import numpy as np
import pytest
import torch

from tests._torch_threads import _one_thread  # noqa: F401
from torchreal.data.augment import RecordAugmentation
from torchreal.features import LogPowerDecay, log_power_features
from torchreal.lightning import RealizationModule
from torchreal.patterns import dichotomy
from torchreal.sim import StructureDescription, default_window
from torchreal.training import TrainingOptions, fit_variants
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


def test_copies_with_a_gain_teach_the_first_stage_to_look_past_it(designed):
    structure, x = designed["structure"], designed["x"]
    rms = float(x.pow(2).mean().sqrt())
    test = designed["test"]
    gained = RecordAugmentation(dt=structure.dt, gain=1.1)(test)
    changed = {}
    for name, augment in (("plain", None), ("augmented", {"gain": [0.85, 1.15]})):
        classifier = fit_variants(
            x,
            designed["y"],
            designed["classes"].num_classes,
            noise=training_noise(rms, augment=augment, dt=structure.dt),
            features=LogPowerDecay(dt=structure.dt, window=designed["window"]),
            exemplars_per_class=2,
            copies=4,
        )["noise_aware"].eval()
        with torch.no_grad():
            changed[name] = float((classifier(gained) != classifier(test)).float().mean())
    # A gain 10 % off moves every log-power feature by 0.19: the plain projection reads it as
    # another class on many records (measured: 50 % on the station, 15 % on the appendage),
    # the augmented one on few (2 and 3 %).
    assert changed["augmented"] <= 0.5 * changed["plain"], changed


def test_the_ranges_are_checked_by_name_and_recorded():
    with pytest.raises(ValueError, match=r"model.augment.gain must be positive"):
        RealizationModule(augment={"gain": [0.0, 1.1]})
    with pytest.raises(ValueError, match=r"model.augment has unknown keys \['stiffness'\]"):
        RealizationModule(augment={"stiffness": [0.98, 1.02]})
    module = RealizationModule(augment={"gain": [0.9, 1.1], "shift": [0.0, 0.1]})
    protocol = module.settings.protocol()
    assert protocol["augment"] == {
        "gain": [0.9, 1.1],
        "offset": [0.0, 0.0],
        "shift": [0.0, 0.1],
        "frequency": [1.0, 1.0],
    }
    assert json.loads(json.dumps(protocol)) == protocol
    assert TrainingOptions().protocol()["augment"] is None
    with pytest.raises(ValueError, match="augment needs dt"):
        training_noise(1.0, augment={"gain": [0.9, 1.1]})
