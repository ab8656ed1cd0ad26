import matplotlib
import numpy as np
import pytest

matplotlib.use('Agg')


@pytest.fixture(scope='session')
def robot():
    import ncsftc_control as nc
    return nc.single_link_robot()


@pytest.fixture(scope='session')
def pp_gains(robot):
    """Pole-placement gains (no LMI solver involved)."""
    import ncsftc_control as nc
    return nc.design_pole_placement(robot)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
