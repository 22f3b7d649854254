"""The pattern classes on their own: one small JSON file, checked whole, refusing bad trees."""

import hashlib
import json

import numpy as np
import pytest

from torchreal.patterns import Partition, PiecewiseLinearSpace, SplitTree
from torchreal.patterns.partition import canonical_json

SPACE = PiecewiseLinearSpace([1.0, 2.0], [0.0, 0.0], [4.0, 8.0])


def three_regions() -> Partition:
    tree = SplitTree()
    tree.split(0, 0, 2.0)  # region 0: theta0 < 2, region 1: theta0 >= 2
    tree.split(1, 1, 4.0)  # region 1 splits on theta1 at 4 into 1 and 2
    return Partition(SPACE, tree, np.array([0.1, 0.2, 0.3]), 0.5, {"seed": 0})


def document(partition: Partition) -> dict:
    return json.loads(partition.to_json())


def rewrite(path, mutate, *, reseal: bool) -> None:
    """Edit the file's partition; with ``reseal`` recompute its checksum (a deliberate edit)."""
    data = json.loads(path.read_text())
    mutate(data["partition"])
    if reseal:
        data["sha256"] = hashlib.sha256(canonical_json(data["partition"]).encode()).hexdigest()
    path.write_text(json.dumps(data))


@pytest.fixture
def saved(tmp_path):
    return three_regions().save(tmp_path / "partition.json")


def test_round_trip_is_small_and_exact(saved):
    partition = three_regions()
    loaded = Partition.load(saved)
    assert loaded.to_dict() == partition.to_dict()
    theta = SPACE.sample(1000, 0)
    np.testing.assert_array_equal(loaded.classify(theta), partition.classify(theta))
    assert [r.lower.tolist() for r in loaded.regions] == [[0, 0], [2, 0], [2, 4]]
    assert saved.stat().st_size < 4096  # the classes only: no training data
    assert set(document(partition)) == {"format", "sha256", "partition"}


@pytest.mark.parametrize(
    "edit",
    [
        lambda p: p["tree"]["leaf"].__setitem__(slice(3, 5), p["tree"]["leaf"][3:5][::-1]),
        lambda p: p["tree"]["cut"].__setitem__(0, 2.5),
        lambda p: p["upper"].__setitem__(0, 5.0),
        lambda p: p["variations"].__setitem__(0, 0.0),
        lambda p: p["info"].__setitem__("seed", 1),
    ],
    ids=["swapped-leaf-labels", "edited-cut", "edited-bound", "edited-variation", "edited-info"],
)
def test_any_edit_breaks_the_checksum(saved, edit):
    rewrite(saved, edit, reseal=False)
    with pytest.raises(ValueError, match="does not match its SHA-256"):
        Partition.load(saved)


def _cycle(p):
    p["tree"]["right"][2] = 0  # node 2 points back at the root


def _shared_child(p):
    p["tree"]["right"][0] = p["tree"]["left"][0]


def _orphan(p):
    for key, value in (("axis", -1), ("cut", 0.0), ("left", -1), ("right", -1), ("leaf", 9)):
        p["tree"][key].append(value)


class _CountedReads(list):
    """A tree's ``axis`` list that counts the node visits (one read of ``axis[node]`` each)
    and stops a walk that goes on past ``budget`` visits, as a loop over a cycle would."""

    def __init__(self, values, budget):
        super().__init__(values)
        self.reads, self.budget = 0, budget

    def __getitem__(self, index):
        self.reads += 1
        if self.reads > self.budget:
            raise RuntimeError(f"the tree's nodes were visited more than {self.budget} times")
        return super().__getitem__(index)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (_cycle, "reached twice"),
        (_shared_child, "reached twice"),
        (_orphan, "not reached from the root"),
        (lambda p: p["tree"]["leaf"].__setitem__(1, 2), "numbered 0 ... R - 1"),
        (lambda p: p["tree"]["axis"].__setitem__(0, 7), "axis in \\[0, 2\\)"),
        (lambda p: p["tree"]["left"].__setitem__(0, 99), "child 99, not a node"),
        (lambda p: p["tree"]["cut"].__setitem__(0, 9.0), "outside its box"),
        (lambda p: p["tree"]["cut"].__setitem__(0, "2"), "'cut' must hold numbers"),
        (lambda p: p["tree"].pop("leaf"), "'leaf' must be a list"),
        (lambda p: p.pop("lower"), "lacks the fields \\['lower'\\]"),
        (lambda p: p["variations"].pop(), "one value per region"),
        (lambda p: p.__setitem__("knots", [2.0, 1.0]), "strictly increasing"),
    ],
)
def test_a_resealed_bad_tree_is_refused_never_followed(saved, edit, message, monkeypatch):
    rewrite(saved, edit, reseal=True)
    counted = []
    from_dict = SplitTree.from_dict.__func__

    def counting_from_dict(cls, data):
        tree = from_dict(cls, data)
        # Validation and then the regions' walk each visit a node at most once.
        tree.axis = _CountedReads(tree.axis, budget=2 * len(tree.axis))
        counted.append(tree.axis)
        return tree

    monkeypatch.setattr(SplitTree, "from_dict", classmethod(counting_from_dict))
    with pytest.raises(ValueError, match=message):
        Partition.load(saved)
    # Refused within two visits per node (a walk round a cycle raises RuntimeError instead).
    assert all(0 < axis.reads <= axis.budget for axis in counted)


def test_truncated_or_foreign_files(saved, tmp_path):
    saved.write_bytes(saved.read_bytes()[:100])
    with pytest.raises(ValueError, match="invalid JSON"):
        Partition.load(saved)
    saved.write_text(json.dumps({"format": "torchreal.partition/1", "tree": {}}))
    with pytest.raises(ValueError, match="not a torchreal.partition/2 file"):
        Partition.load(saved)
    saved.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ValueError, match="not UTF-8"):
        Partition.load(saved)
    with pytest.raises(FileNotFoundError):
        Partition.load(tmp_path / "absent.json")


def test_classify_stops_on_a_tree_that_skipped_validation():
    tree = SplitTree(axis=[0, 0], cut=[1.0, 1.0], left=[1, 0], right=[1, 0], leaf=[-1, -1])
    with pytest.raises(ValueError, match="does not reach a leaf"):
        tree.classify(np.array([[0.5, 0.5]]))
