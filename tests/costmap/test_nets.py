import numpy as np
import pytest
import torch
from torch.nn import functional as F

from costmap.errors import ModelError
from costmap.grid import INPUT_CHANNELS
from costmap.model import CostModel, load_model, save_weights, sliding_max
from costmap.nets import PaperNet, SocialUNet, build, count_parameters


def test_paper_architecture_has_342049_parameters():
    assert count_parameters(PaperNet()) == 342_049


@pytest.mark.parametrize("arch", ["paper", "sunet"])
def test_shapes(arch):
    out = build(arch)(torch.zeros(3, INPUT_CHANNELS, 120, 120))
    assert out.shape == (3, 1, 120, 120)


def test_paper_net_sees_the_papers_colour_encoding():
    # white background, person (0, 255, 255), goal (255, 0, 255), scaled by 1/255
    net = PaperNet()
    seen = {}

    def grab(module, inputs):
        seen["x"] = inputs[0]

    net.enc[0].register_forward_pre_hook(grab)
    x = torch.zeros(1, INPUT_CHANNELS, 120, 120)
    x[0, 0, 5, 5] = 1.0
    x[0, 1, 7, 7] = 1.0
    net(x)
    img = seen["x"][0]
    assert img[:, 0, 0].tolist() == [1.0, 1.0, 1.0]
    assert img[:, 5, 5].tolist() == [0.0, 1.0, 1.0]
    assert img[:, 7, 7].tolist() == [1.0, 0.0, 1.0]


def test_sunet_folds_each_4x4_cell_as_the_1x1_convolution_of_its_unshuffled_channels():
    # the fold is computed as a stride-4 convolution; it must equal the documented 1×1
    # convolution of pixel_unshuffle(x, 4), whose channel c·16 + 4i + j is channel c at (i, j)
    torch.manual_seed(0)
    net = SocialUNet().eval()
    seen = {}
    net.stem.register_forward_pre_hook(lambda module, inputs: seen.update(h=inputs[0]))
    x = torch.rand(2, INPUT_CHANNELS, 120, 120)
    with torch.no_grad():
        net(x)
        expected = torch.relu(net.fold(torch.nn.functional.pixel_unshuffle(x, 4)))
        # one cell by hand: output cell (3, 5) reads input rows 12–15, columns 20–23
        w = net.fold.weight[:, :, 0, 0]
        cell = x[0, :, 12:16, 20:24].reshape(-1)  # channel-major, then row, then column
        by_hand = torch.relu(w @ cell + net.fold.bias)
    torch.testing.assert_close(seen["h"], expected, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(seen["h"][0, :, 3, 5], by_hand, rtol=1e-5, atol=1e-5)


def test_unknown_architecture():
    with pytest.raises(ValueError, match="unknown architecture 'resnet'"):
        build("resnet")


def test_weights_round_trip_and_traced_inference_matches_eager(tmp_path):
    torch.manual_seed(0)
    net = SocialUNet()
    save_weights(net, "sunet", tmp_path / "w.safetensors", {"command": "test"})
    model = load_model(tmp_path / "w.safetensors", closing=1)  # the network's map as it is
    assert model.arch == "sunet" and model.meta["command"] == "test"
    rng = np.random.default_rng(0)
    people = rng.uniform(-10, 10, (6, 2))
    cost = model.predict(people, np.array([2.0, 3.0]))
    from costmap.grid import rasterize

    with torch.inference_mode():
        eager = torch.sigmoid(
            net.eval()(torch.from_numpy(rasterize(people, np.array([2.0, 3.0]))[None]))
        )
    np.testing.assert_allclose(cost, eager[0, 0].numpy(), atol=1e-5)
    assert cost.shape == (120, 120) and cost.dtype == np.float32


def test_closing_fills_gaps_of_two_cells_and_keeps_wider_openings():
    class Fixed(torch.nn.Module):  # a network that returns one map whatever the input
        def __init__(self, logits: torch.Tensor) -> None:
            super().__init__()
            self.register_buffer("logits", logits)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return self.logits + 0.0 * x[:, :1]

    logits = torch.full((1, 1, 120, 120), -5.0)
    logits[0, 0, 60, 10:100] = 5.0  # a wall along row 60 ...
    logits[0, 0, 60, 30:32] = -5.0  # ... with a gap of 2 cells (closed)
    logits[0, 0, 60, 70:73] = -5.0  # ... and an opening of 3 (kept)
    logits[0, 0, 20, 20] = 5.0  # a lone obstacle cell stays one cell
    grids = np.zeros((1, 6, 120, 120), dtype=np.float32)
    closed = CostModel(Fixed(logits), "sunet").predict_grids(grids)[0] >= 0.5
    raw = CostModel(Fixed(logits), "sunet", closing=1).predict_grids(grids)[0] >= 0.5
    assert raw.sum() == 90 - 5 + 1
    assert closed[60, 30:32].all() and not closed[60, 70:73].any()
    assert closed.sum() == raw.sum() + 2  # nothing else changed
    assert closed[20, 20] and closed[19:22, 19:22].sum() == 1
    # the outermost two cells keep the network's map: a 1-cell gap there stays open
    edge = torch.full((1, 1, 120, 120), -5.0)
    edge[0, 0, 1, 10:20] = 5.0
    edge[0, 0, 1, 15] = -5.0
    edge[0, 0, 5, 10:20] = 5.0
    edge[0, 0, 5, 15] = -5.0
    closed = CostModel(Fixed(edge), "sunet").predict_grids(grids)[0] >= 0.5
    assert not closed[1, 15] and closed[5, 15]
    with pytest.raises(ModelError, match="closing must be an odd number of cells ≥ 1, got 2"):
        CostModel(SocialUNet(), "sunet", closing=2)


def test_sliding_max_is_the_pooling_it_replaces():
    x = torch.tensor([[[[1.0, 5.0, 2.0, 0.0], [0.0, 0.0, 3.0, -1.0], [4.0, 0.0, 0.0, 9.0]]]])
    expected = torch.tensor([[[[5.0, 5.0, 5.0, 3.0], [5.0, 5.0, 9.0, 9.0], [4.0, 4.0, 9.0, 9.0]]]])
    assert torch.equal(sliding_max(x, 3), expected)  # by hand: each cell's 3×3 neighbourhood
    assert torch.equal(sliding_max(x, 1), x)
    g = torch.Generator().manual_seed(0)
    for size in (3, 5):
        y = torch.randn(3, 1, 120, 120, generator=g).contiguous(memory_format=torch.channels_last)
        assert torch.equal(sliding_max(y, size), F.max_pool2d(y, size, stride=1, padding=size // 2))
    with pytest.raises(ModelError, match="size must be an odd number of cells ≥ 1, got 4"):
        sliding_max(x, 4)


def test_bad_weights_files(tmp_path):
    with pytest.raises(ModelError, match="weights not found"):
        load_model(tmp_path / "missing.safetensors")
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"\x00" * 64)
    with pytest.raises(ModelError, match="not a readable safetensors file"):
        load_model(junk)
    save_weights(PaperNet(), "sunet", tmp_path / "wrong.safetensors", {})
    with pytest.raises(ModelError, match="do not fit architecture 'sunet'"):
        load_model(tmp_path / "wrong.safetensors")


def test_predict_grids_validates_shape():
    model = CostModel(SocialUNet(), "sunet")
    with pytest.raises(ModelError, match=r"expected shape \(_, 6, 120, 120\)"):
        model.predict_grids(np.zeros((1, 3, 120, 120)))
    assert model.predict_scenes([]).shape == (0, 120, 120)
