import numpy as np
import pytest

from torchreal.sim import SpaceStation, Structure

# A two-link cantilever hanging from a damped hinge at its root, set swinging by a keyframe.
CANTILEVER = """
<mujoco model="cantilever">
  <option timestep="0.01" integrator="RK4" gravity="0 0 0"/>
  <worldbody>
    <body name="root_link">
      <joint name="root" type="hinge" axis="0 1 0" stiffness="40" damping="0.01"/>
      <geom type="capsule" fromto="0 0 0 1 0 0" size="0.05" mass="1"/>
      <body name="tip_link" pos="1 0 0">
        <joint name="elbow" type="hinge" axis="0 1 0" stiffness="60" damping="0.01"/>
        <geom type="capsule" fromto="0 0 0 1 0 0" size="0.05" mass="1"/>
        <site name="tip" pos="1 0 0"/>
      </body>
    </body>
  </worldbody>
  <sensor>
    <frameangacc name="tip_angacc" objtype="site" objname="tip"/>
    <jointvel name="root_rate" joint="root"/>
  </sensor>
  <keyframe>
    <key name="released" qpos="0.05 -0.02"/>
  </keyframe>
</mujoco>
"""

CANTILEVER_KNOTS = np.array([0.05, 0.1, 0.2])


def make_cantilever(**options):
    options.setdefault("duration", 5.0)
    options.setdefault("keyframe", "released")
    options.setdefault("upper", lambda x: 2.0 * x)
    return Structure(
        CANTILEVER, joints="root", sensors=["tip_angacc"], knots=CANTILEVER_KNOTS, **options
    )


@pytest.fixture(scope="session")
def cantilever():
    return make_cantilever(nthread=1)


@pytest.fixture(scope="session")
def station():
    """The default station, full length."""
    return SpaceStation(nthread=1)


@pytest.fixture(scope="session")
def short_station():
    """The station with a 5 s recording, for tests that need many simulations."""
    return SpaceStation(duration=5.0, nthread=1)
