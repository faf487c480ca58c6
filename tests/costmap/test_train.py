import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from costmap.grid import GRID
from costmap.model import load_model
from costmap.scenes import Scene
from costmap.train import TrainConfig, _dihedral, make_batch, mouth_mask, train

TINY = TrainConfig(samples=8 * 4, epochs=1, batch_size=8, workers=0, checkpoint_every=2, warmup=1)


def test_batches_are_deterministic_and_labelled():
    x1, y1, m1 = make_batch(5, 3, 8, 2)
    x2, y2, m2 = make_batch(5, 3, 8, 2)
    assert np.array_equal(x1, x2) and np.array_equal(y1, y2) and np.array_equal(m1, m2)
    assert x1.shape == (8, 6, 120, 120) and y1.shape == m1.shape == (8, 1, 120, 120)
    assert set(np.unique(y1)) <= {0.0, 1.0}
    assert not np.any((m1 > 0) & (y1 > 0))  # the entrance weight only marks free cells
    assert not np.array_equal(make_batch(5, 4, 8, 2)[0], x1)


def test_dihedral_views_are_the_eight_symmetries():
    a = np.arange(16.0).reshape(4, 4)
    views = {_dihedral(a, k).tobytes() for k in range(8)}
    assert len(views) == 8
    assert np.array_equal(_dihedral(a, 1), np.rot90(a))
    assert np.array_equal(_dihedral(a, 4), a[:, ::-1])


def test_resumed_training_equals_uninterrupted(tmp_path):
    torch.set_num_threads(1)
    full = tmp_path / "full.safetensors"
    train(TINY, full, progress=False)
    part = tmp_path / "part.safetensors"
    train(TINY, part, progress=False, stop_after=2)
    assert not part.exists() and (tmp_path / "part.safetensors.ckpt").is_file()
    train(TINY, part, progress=False, resume=True)
    a, b = load_file(str(full)), load_file(str(part))
    assert a.keys() == b.keys()
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=0, atol=1e-6)
    assert load_model(part).arch == "sunet"
    torch.set_num_threads(2)


def test_resume_refuses_other_config(tmp_path):
    out = tmp_path / "w.safetensors"
    train(TINY, out, progress=False, stop_after=2)
    with pytest.raises(ValueError, match="cannot resume"):
        train(TrainConfig(**{**TINY.__dict__, "lr": 1e-4}), out, progress=False, resume=True)
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        train(TINY, tmp_path / "other.safetensors", progress=False, resume=True)


def test_mouth_mask_surrounds_the_open_end_of_the_queue():
    # goal at the origin, queue along +x: people at 1, 2 m; the walls end 0.8 m past the tail
    scene = Scene(people=np.array([[1.0, 0.0], [2.0, 0.0]]), goal=np.zeros(2), queue=(0, 1))
    m = mouth_mask(scene, 0.5)
    pts = GRID.cell_to_world(*np.nonzero(m))
    assert np.all(np.linalg.norm(pts - [2.8, 0.0], axis=1) <= 0.5)
    assert m.sum() == pytest.approx(np.pi * 0.5**2 / 0.2**2, rel=0.25)
    assert not mouth_mask(Scene(people=np.array([[1.0, 0.0]]), goal=np.zeros(2)), 0.5).any()
