"""Fuzzing a model directory's ``structure.json``: any value of any field, resealed as a forger.

Every mutation (a field of the description or of its options set to a value of another type, out
of range, nested, or removed; a field added) either loads or is refused with a
:class:`~torchreal.model.ModelDirectoryError` (a ``ValueError``) naming the file: never another
exception. The manifest is resealed each time, so the checksum is no shield and the fields' own
checks are what is tested. Each example must end within the deadline (loading the two programs
dominates: about 0.3 s on 2 shared cores).
"""

import hashlib
import json
import shutil
from pathlib import Path

import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests._models import write_model_dir
from tests._torch_threads import _one_thread  # noqa: F401
from torchreal.model import ModelDirectoryError, load_model
from torchreal.sim import StructureDescription

pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit.:DeprecationWarning")

NUM_SAMPLES = 800

# JSON values of every kind, finite (NaN and Infinity are refused as JSON before any field).
VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**70), max_value=2**70)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=12),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=8,
)


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    torch.set_num_threads(1)
    directory = tmp_path_factory.mktemp("model")
    write_model_dir(directory, StructureDescription.station(duration=NUM_SAMPLES * 0.01))
    return directory


def _reseal(directory: Path, data: dict) -> None:
    """Write ``structure.json`` from ``data``, the MJCF's digest and the manifest's kept in step."""
    if isinstance(data.get("mjcf"), str):
        data["mjcf_sha256"] = hashlib.sha256(data["mjcf"].encode()).hexdigest()
    text = json.dumps(data).encode()
    (directory / "structure.json").write_bytes(text)
    manifest = json.loads((directory / "manifest.json").read_text())
    entry = {"sha256": hashlib.sha256(text).hexdigest(), "bytes": len(text)}
    manifest["files"]["structure.json"] = entry
    (directory / "manifest.json").write_text(json.dumps(manifest))


@settings(
    max_examples=12,
    deadline=10_000,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    where=st.sampled_from(["options", "top"]),
    key=st.sampled_from(
        ["duration", "dt", "knots", "sensors", "slew_angle", "slew_duration", "damping_bounds"]
        + ["kind", "format", "mjcf", "options", "unknown"]
    ),
    value=VALUES,
    remove=st.booleans(),
)
def test_any_structure_field_loads_or_is_refused_by_name(
    model_dir, tmp_path_factory, where, key, value, remove
):
    copy = Path(shutil.copytree(model_dir, tmp_path_factory.mktemp("fuzz") / "model"))
    data = json.loads((copy / "structure.json").read_text())
    target = data["options"] if where == "options" else data
    if remove:
        target.pop(key, None)
    else:
        target[key] = value
    _reseal(copy, data)
    try:
        load_model(copy)
    except ModelDirectoryError as error:
        assert str(error).startswith("structure.json"), error
    finally:
        shutil.rmtree(copy.parent, ignore_errors=True)
