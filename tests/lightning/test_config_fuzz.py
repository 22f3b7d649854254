"""Fuzzing the training configuration's ``data.*`` and ``model.*`` values, as the job reads them.

The job builds ``ResponseDataModule(**data)`` and ``RealizationModule(**model)`` from the YAML
before anything is simulated; with any one value replaced by a JSON value of any type or range
(what a YAML file can hold), construction succeeds or raises ``ValueError``/``TypeError``: never
another exception, and never the dichotomy's simulations (``setup`` is not called). The command
line's own path to these constructors (``error:``, exit 2) is tested option by option in
``test_options.py``.
"""

import contextlib
import warnings

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from torchreal.lightning import RealizationModule, ResponseDataModule

VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**70), max_value=2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=2)
    ),
    max_leaves=6,
)
# The quick configuration's data section, small enough to build in milliseconds.
DATA = {
    "duration": 6.0,
    "slew_duration": 4.0,
    "samples_per_region": 6,
    "max_regions": 3,
    "num_test": 6,
    "fine_knots": 8,
    "batch_size": 8,
    "progress": False,
}
DATA_KEYS = [
    *DATA,
    "structure",
    "features",
    "knots",
    "damping_bounds",
    "relative_threshold",
    "train_snr",
    "seed",
    "nthread",
]
MODEL_KEYS = [
    "exemplars_per_class",
    "num_components",
    "shrinkage",
    "lr",
    "attract_epochs",
    "lvq_mode",
    "train_snrs",
    "train_levels",
    "train_floor",
    "copies",
    "recommended",
    "seed",
    "fisher_cells",
]
FUZZ = settings(
    max_examples=40,
    deadline=5_000,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@FUZZ
@given(key=st.sampled_from(DATA_KEYS), value=VALUES)
def test_any_data_value_builds_or_is_refused(tmp_path, key, value):
    options = DATA | {key: value, "cache_dir": str(tmp_path / "cache")}
    with contextlib.suppress(ValueError, TypeError), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ResponseDataModule(**options)
    assert not (tmp_path / "cache").exists()  # nothing simulated


@FUZZ
@given(key=st.sampled_from(MODEL_KEYS), value=VALUES)
def test_any_model_value_builds_or_is_refused(key, value):
    with contextlib.suppress(ValueError, TypeError):
        RealizationModule(**{key: value})


@pytest.mark.parametrize("key", ["nthread", "batch_size", "num_test", "fine_knots"])
def test_a_huge_count_is_refused_or_costs_nothing(tmp_path, key):
    # 2**62 threads or rows: built lazily or refused, never allocated up front.
    options = DATA | {key: 2**62, "cache_dir": str(tmp_path / "cache")}
    try:
        ResponseDataModule(**options)
    except (ValueError, TypeError) as error:
        assert f"data.{key}" in str(error)
