"""Fixtures for the agents specification tests (the thesis network itself is in tests/conftest.py)."""

import numpy as np
import pytest

from agents.playback.engine import EpochInput
from channel.links import link_gains
from channel.vehicular.road import street_lights
from channel.vehicular.links import epoch_network
from channel.vehicular.vehicles import Fleet, standard_vehicle


@pytest.fixture
def init_2d() -> np.ndarray:
    """(units, 2) m start of every run: the closest connected ceiling LED, (1, 1) and (9, 9) (thesis Sec. 5.5.2)."""
    return np.array([[1.0, 1.0], [9.0, 9.0]])


@pytest.fixture
def road_fleet():
    """road_fleet(n): n cars with the highway scenario's hardware under 8 m street lights every 25 m."""
    def make(n: int) -> Fleet:
        r = np.radians
        car = standard_vehicle("car", length_m=4.5, width_m=1.8, height_m=1.5, lamp_height_m=0.7, headlight_power_w=1,
                               headlight_order=1, headlight_fov_rad=r(60), taillight_power_w=1, taillight_order=1,
                               taillight_fov_rad=r(60), pd_area_m2=1e-4, pd_fov_rad=r(60), roof_pd_fov_rad=r(70))
        lights = street_lights(length_m=200, spacing_m=25, height_m=8, road_half_width_m=5.25, power_w=20, order=1,
                               fov_rad=r(80))
        return Fleet(tuple(f"V{j}" for j in range(n)), (car,) * n, lights)
    return make


@pytest.fixture
def road_epoch():
    """road_epoch(fleet, k, centre, present, speed=None, heading=None, dt=0.1, rss=None): the noiseless
    (or ``rss``) epoch input of vehicles heading along +x at ``centre`` (vehicles, 2) m."""
    def make(fleet, k, centre, present, speed=None, heading=None, dt=0.1, rss=None) -> EpochInput:
        net, _ = epoch_network(fleet, np.where(present[:, None], centre, np.nan), np.zeros(len(centre)), range_m=40)
        truth = fleet.positions(np.where(present[:, None], centre, 0.0))
        n = len(centre)
        return EpochInput(epoch=k, time_s=k * dt, dt_s=dt, network=net,
                          measurements=link_gains(net, truth) if rss is None else rss(net, truth),
                          sigma_w=np.full(net.n_links, 1.336e-8), present=present,
                          speed_mps=np.zeros(n) if speed is None else speed,
                          heading_rad=np.zeros(n) if heading is None else heading)
    return make
