import numpy as np
import pytest

from wdpr.geometry import load_geometry
from wdpr.model import build_model
from wdpr.params import load_physical_params


@pytest.fixture(scope="session")
def params():
    return load_physical_params()


@pytest.fixture(scope="session")
def model(params):
    return build_model(load_geometry("table1-corrected"), params)


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def random_pose(rng, spread_m=0.1, spread_rad=0.3):
    pose = np.array([0.0, 0.0, -0.582, 0.0, 0.0, 0.0])
    pose[:3] += rng.uniform(-spread_m, spread_m, 3)
    pose[3:] += rng.uniform(-spread_rad, spread_rad, 3)
    return pose
