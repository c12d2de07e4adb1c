import numpy as np
import pytest

from gac_runtime.kinematics import Kinematics
from gac_runtime.robots import LRMATE200ID7L


@pytest.fixture(scope="session")
def robot():
    return LRMATE200ID7L


@pytest.fixture(scope="session")
def kin(robot):
    return Kinematics(robot)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
