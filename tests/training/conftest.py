import pytest

from tests.training._problems import STRUCTURES, structure_problem


@pytest.fixture(scope="module", params=sorted(STRUCTURES))
def problem(request, tmp_path_factory):
    """``(designed, datasets, features)`` of each structure at the first stage's test size
    (16 samples per region, at most 4 classes, 24 test cases); a module may define its own."""
    return structure_problem(
        request.param,
        tmp_path_factory.mktemp("cache"),
        samples_per_region=16,
        max_regions=4,
        num_test=24,
    )
