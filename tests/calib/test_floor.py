import numpy as np
import pytest

from calib.camera import CameraModel
from calib.errors import CalibError
from calib.floor import estimate_floor
from tests.helpers import K, render_floor

CAM = CameraModel(640, 480, K, [], "none", "cam")


@pytest.mark.parametrize(
    ("h", "pitch_deg", "roll_deg"), [(1.1, 15.0, 0.0), (1.3, 25.0, 2.0), (0.9, 5.0, -1.5)]
)
def test_floor_estimate_recovers_height_pitch_roll(h, pitch_deg, roll_deg):
    rng = np.random.default_rng(1)
    depth = render_floor(h, np.deg2rad(pitch_deg), np.deg2rad(roll_deg), 0.003, rng)
    est = estimate_floor(depth, CAM, np.random.default_rng(0))
    assert abs(est.height - h) < 0.02
    assert abs(np.rad2deg(est.pitch) - pitch_deg) < 0.5
    assert abs(np.rad2deg(est.roll) - roll_deg) < 0.5
    # the estimated pose puts floor pixels back at z = 0
    assert est.pose().apply(np.array([0.0, 0.0, 0.0]))[2] == pytest.approx(est.height)


def test_no_floor_is_an_error():
    depth = np.full((480, 640), 2.0)  # a wall filling the view
    with pytest.raises(CalibError, match="no floor plane found"):
        estimate_floor(depth, CAM, np.random.default_rng(0))
    with pytest.raises(CalibError, match="valid depth pixels"):
        estimate_floor(np.full((480, 640), np.nan), CAM, np.random.default_rng(0))
    with pytest.raises(CalibError, match=r"expected shape \(480, 640\)"):
        estimate_floor(np.zeros((10, 10)), CAM, np.random.default_rng(0))


def test_real_hsr_frames_without_floor_depth_are_refused():
    # the HSR recordings show a shiny floor with no valid depth: no estimate, a clear error
    from bags.reader import Recording, SyncConfig
    from tests.realdata import REAL

    bags = sorted(REAL.glob("hero_rgbd_person_*.bag"))
    if not bags:
        pytest.skip("shared/data/real not present")
    with Recording([bags[1]], sync=SyncConfig(pair_tolerance_ns=400_000_000)) as rec:
        frame = next(rec.frames()).rgbd
    with pytest.raises(CalibError, match="is the floor in view with valid depth"):
        estimate_floor(frame.depth, frame.camera, np.random.default_rng(0))
