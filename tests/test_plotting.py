"""torchreal's figures leave the user's matplotlib backend and pyplot's figures alone."""

import matplotlib
import matplotlib.image
import matplotlib.pyplot as plt
import numpy as np
import pytest

from torchreal.inference.realization import Realization, plot_realization
from torchreal.patterns import Partition, PiecewiseLinearSpace, SplitTree
from torchreal.patterns.plots import plot_class_bands, plot_class_boxes
from torchreal.sim import SpaceStation
from torchreal.sim.plots import plot_responses

SPACE = PiecewiseLinearSpace([1.0, 2.0], [0.0, 0.0], [4.0, 8.0])


def partition() -> Partition:
    tree = SplitTree()
    tree.split(0, 0, 2.0)
    tree.split(1, 1, 4.0)
    return Partition(SPACE, tree, np.array([0.1, 0.2, 0.3]), 0.5, {"seed": 0})


def realization() -> Realization:
    return Realization(
        class_index=1,
        knots=SPACE.knots,
        lower=np.array([2.0, 4.0]),
        upper=np.array([4.0, 8.0]),
        scores=np.array([-3.0, -1.0, -2.0]),
        probabilities=np.array([0.2, 0.5, 0.3]),
        confidence=0.5,
        distance=0.4,
        reject_distance=1.0,
        reject=False,
    )


def draw_responses(path):
    station = SpaceStation()
    torques = station.parameter_space.sample(2, np.random.default_rng(0))
    responses = np.random.default_rng(1).normal(size=(2, station.time.size))
    return plot_responses(station, torques, responses, path)


# Each drawing function, and the size in pixels its figure must have: figsize (in) times dpi.
DRAWINGS = {
    "class_bands": (lambda path: plot_class_bands(partition(), path), (3 * 3.2, 2.6), 110),
    "class_boxes": (lambda path: plot_class_boxes(partition(), path), (3.6, 3.2), 110),
    "realization": (
        lambda path: plot_realization(realization(), np.sin(np.arange(500.0)), path),
        (11, 3.8),
        110,
    ),
    "responses": (draw_responses, (12, 4.2), 120),
}


@pytest.fixture
def svg_backend():
    previous = matplotlib.get_backend()
    matplotlib.use("svg")
    yield
    matplotlib.use(previous)


@pytest.mark.parametrize("name", sorted(DRAWINGS))
def test_drawing_keeps_the_backend_and_writes_the_png(tmp_path, svg_backend, name):
    draw, (width, height), dpi = DRAWINGS[name]
    open_before = plt.get_fignums()
    path = draw(tmp_path / f"{name}.png")
    assert matplotlib.get_backend() == "svg"
    assert plt.get_fignums() == open_before  # no figure left in pyplot's list
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = matplotlib.image.imread(path)
    assert image.shape[:2] == (round(height * dpi), round(width * dpi))
    assert image[..., :3].std() > 0.05  # something was drawn, not a blank canvas


def _published_slider():
    pytest.importorskip("gymnasium", reason="the published models (dev extra)")
    from importlib import resources

    from torchreal.sim import StructureDescription

    mjcf = resources.files("gymnasium") / "envs" / "mujoco" / "assets"
    return StructureDescription.from_config(
        {
            "mjcf": str(mjcf / "inverted_double_pendulum.xml"),
            "joints": ["slider"],
            "sensors": ["qacc:slider"],
            "initial": {"qpos": {"hinge": 2.94}},
            "knots": [0.05, 0.1],
            "upper": 20.0,
            "duration": 1.0,
        }
    ).build()


@pytest.mark.parametrize(
    "structure, expected",
    [
        (None, ("rate", "f(rate)", "response")),
        (
            SpaceStation,
            (
                "gimbal rate (mrad/s)",
                "damping torque (N m)",
                "panels' angular acceleration (rad/s$^2$)",
            ),
        ),
        (
            _published_slider,
            ("slider rate (m/s)", "damping force (N)", "slider acceleration (m/s$^2$)"),
        ),
    ],
    ids=["no structure", "station", "published slide joint"],
)
def test_the_realization_axes_are_the_structures(
    tmp_path, svg_backend, monkeypatch, structure, expected
):
    import torchreal.inference.realization as module

    drawn = []
    monkeypatch.setattr(module, "save_figure", lambda figure, path: drawn.append(figure) or path)
    given = None if structure is None else structure()
    plot_realization(realization(), np.sin(np.arange(500.0)), tmp_path / "r.png", structure=given)
    record, band = drawn[0].axes[:2]
    assert (band.get_xlabel(), band.get_ylabel(), record.get_ylabel()) == expected
    # An argument still wins over the structure's label.
    plot_realization(
        realization(), np.zeros(50), tmp_path / "r.png", structure=given, x_label="w (rad/s)"
    )
    assert drawn[1].axes[1].get_xlabel() == "w (rad/s)"


@pytest.mark.parametrize(
    "structure, expected",
    [
        (
            SpaceStation,
            ("gimbal rate (mrad/s)", "damping torque (N m)", "panels' angular acceleration"),
        ),
        (_published_slider, ("slider rate (m/s)", "damping force (N)", "slider acceleration")),
    ],
    ids=["station", "published slide joint"],
)
def test_the_responses_axes_are_the_structures(
    tmp_path, svg_backend, monkeypatch, structure, expected
):
    import torchreal.sim.plots as module

    drawn = []
    monkeypatch.setattr(module, "save_figure", lambda figure, path, dpi: drawn.append(figure))
    built = structure()
    torques = built.parameter_space.sample(2, np.random.default_rng(0))
    plot_responses(built, torques, np.zeros((2, built.time.size)), tmp_path / "r.png")
    unknown, response = drawn[0].axes
    assert (unknown.get_xlabel(), unknown.get_ylabel()) == expected[:2]
    assert response.get_ylabel().startswith(expected[2]), response.get_ylabel()
