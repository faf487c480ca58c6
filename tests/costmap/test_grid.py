import numpy as np
import pytest

from costmap.errors import GridError
from costmap.grid import BLUR_SIGMAS, GRID, INPUT_CHANNELS, GridSpec, SocialCostmap, rasterize


def test_person_lands_in_hand_computed_cell_and_back():
    # x = 1.05 m → col floor((1.05 + 12) / 0.2) = 65; y = -2.3 m → row floor(9.7 / 0.2) = 48
    rows, cols = GRID.world_to_cell(np.array([[1.05, -2.3]]))
    assert (rows[0], cols[0]) == (48, 65)
    centre = GRID.cell_to_world(rows, cols)[0]
    np.testing.assert_allclose(centre, [1.1, -2.3 + 0.0])  # centre of col 65 is -12 + 65.5·0.2


def test_robot_cell_and_corners():
    assert tuple(int(a[0]) for a in GRID.world_to_cell(np.zeros((1, 2)))) == (60, 60)
    np.testing.assert_allclose(GRID.origin((1.0, 2.0)), [-11.0, -10.0])
    np.testing.assert_allclose(GRID.cell_to_world([0], [0])[0], [-11.9, -11.9])
    assert GRID.contains(np.array([[11.99, -12.0], [12.0, 0.0]])).tolist() == [True, False]


def test_cell_round_trip_every_cell():
    rr, cc = np.mgrid[0:120, 0:120]
    xy = GRID.cell_to_world(rr.ravel(), cc.ravel())
    r, c = GRID.world_to_cell(xy)
    assert np.array_equal(r, rr.ravel()) and np.array_equal(c, cc.ravel())


def test_rasterize_subcell_weights_and_channels():
    # a person exactly at a cell centre fills that cell; halfway between two centres splits 50/50
    x = rasterize(np.array([[0.1, 0.1], [2.2, 0.1]]), np.array([-0.1, -0.1]))
    assert x.shape == (INPUT_CHANNELS, 120, 120) and x.dtype == np.float32
    assert x[0, 60, 60] == pytest.approx(1.0)
    assert x[0, 60, 70] == pytest.approx(0.5) and x[0, 60, 71] == pytest.approx(0.5)
    assert x[0].sum() == pytest.approx(2.0)
    assert x[1, 59, 59] == pytest.approx(1.0) and x[1].sum() == pytest.approx(1.0)


def test_rasterize_no_goal_and_empty():
    x = rasterize(np.zeros((0, 2)), None)
    assert not x.any()


def test_rasterize_rejects_nan():
    with pytest.raises(GridError, match="finite"):
        rasterize(np.array([[np.nan, 0.0]]), None)


def test_costmap_record_validates_and_encodes():
    cost = np.zeros((120, 120), dtype=np.float32)
    cost[0, 0], cost[0, 1], cost[0, 2] = 1.0, 0.494, 0.505
    m = SocialCostmap(5, "odom", np.array([-12.0, -12.0]), 0.2, cost)
    v = m.to_occupancy_values()
    assert v.dtype == np.int8 and v.shape == (14400,)
    assert v[:3].tolist() == [100, 49, 50]
    with pytest.raises(GridError, match=r"expected shape \(2,\), got \(3,\)"):
        SocialCostmap(0, "odom", np.zeros(3), 0.2, cost)
    with pytest.raises(GridError, match=r"in \[0, 1\]"):
        SocialCostmap(0, "odom", np.zeros(2), 0.2, cost + 2)


def test_custom_grid_spec():
    spec = GridSpec(size=10, resolution=1.0)
    assert spec.extent == 10.0
    r, c = spec.world_to_cell(np.array([[-5.0, 4.99]]))
    assert (r[0], c[0]) == (9, 0)


def test_gaussian_channels_peak_at_the_exact_position():
    # a person 0.1 m right of a cell centre: the bump there is exp(-0.1² / (2σ²))
    x = rasterize(np.array([[0.2, 0.1]]), None)
    for k, sigma in enumerate(BLUR_SIGMAS):
        bump = x[2 + 2 * k]
        assert bump[60, 60] == pytest.approx(np.exp(-(0.1**2) / (2 * sigma**2)), rel=1e-5)
        assert bump[60, 61] == pytest.approx(bump[60, 60], rel=1e-5)  # symmetric about x = 0.2
        assert bump[61, 60] == pytest.approx(
            bump[60, 60] * np.exp(-(0.2**2) / (2 * sigma**2)), rel=1e-5
        )
        assert not x[3 + 2 * k].any()  # no goal


def test_gaussian_bumps_clip_at_the_grid_edge():
    x = rasterize(np.array([[-11.9, -11.9]]), np.array([11.9, 11.9]))
    assert x[2, 0, 0] == pytest.approx(1.0) and x[5, 119, 119] == pytest.approx(1.0)
