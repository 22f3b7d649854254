"""Small trained-classifier problems on the station and the appendage, shared by the tests."""

from torchreal.features import LogPowerDecay
from torchreal.sim import StructureDescription, default_window
from torchreal.training import design_classes, experiment_datasets

STRUCTURES = {
    "station": StructureDescription.station(duration=10.0),
    "appendage": StructureDescription.from_config({"appendage": {"duration": 12.0}}),
}


def structure_problem(name, cache, *, samples_per_region, max_regions, num_test):
    """``(designed, datasets, features)`` of structure ``name``: its classes, the protocol's
    datasets (cached under ``cache``) and the log-power features of its own window."""
    description = STRUCTURES[name]
    structure = description.build(nthread=1)
    designed = design_classes(
        structure,
        features={},
        samples_per_region=samples_per_region,
        max_regions=max_regions,
        cache_dir=cache,
        progress=False,
    )
    datasets = experiment_datasets(
        description,
        structure,
        designed,
        num_test=num_test,
        fine_knots=8,
        progress=False,
        cache_dir=cache,
    )
    features = LogPowerDecay(
        dt=structure.dt, window=default_window(structure), num_samples=structure.num_samples
    )
    return designed, datasets, features
