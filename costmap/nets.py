"""Encoder-decoder networks from the social grid (B, C, 120, 120) to cost logits (B, 1, 120, 120).

Input channels: see ``costmap.grid.rasterize`` (0 people, 1 goal as points, then Gaussian
renderings). Networks return logits; apply a sigmoid for costs in [0, 1].
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from costmap.grid import INPUT_CHANNELS

__all__ = ["ARCHS", "PaperNet", "SocialUNet", "build", "count_parameters"]


def _conv(cin: int, cout: int, dilation: int = 1) -> nn.Conv2d:
    return nn.Conv2d(cin, cout, 3, padding=dilation, dilation=dilation)


class PaperNet(nn.Module):
    """The paper's encoder-decoder (342,049 parameters), fed the paper's colour encoding.

    White background, a person (0, 255, 255), the goal (255, 0, 255), scaled by 1/255: so
    R = 1 − goal... is built from our two channels as R = 1 − people, G = 1 − goal, B = 1.
    """

    def __init__(self) -> None:
        super().__init__()
        widths = [3, 16, 32, 64, 128]
        self.enc = nn.ModuleList(_conv(a, b) for a, b in zip(widths[:-1], widths[1:]))
        self.mid = _conv(128, 128)
        self.dec = nn.ModuleList(_conv(a, b) for a, b in ((128, 64), (64, 32), (32, 16)))
        self.out = _conv(16, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        people, goal = x[:, :1], x[:, 1:2]
        h = torch.cat([1.0 - people, 1.0 - goal, torch.ones_like(people)], dim=1)
        for i, conv in enumerate(self.enc):
            h = F.relu(conv(h))
            if i < 3:
                h = F.max_pool2d(h, 2)
        h = F.relu(self.mid(h))
        for conv in self.dec:
            h = F.relu(conv(F.interpolate(h, scale_factor=2, mode="nearest")))
        return self.out(h)


class _Block(nn.Module):
    """Residual 3×3 convolution pair with a dilation (grows the receptive field cheaply)."""

    def __init__(self, ch: int, dilation: int) -> None:
        super().__init__()
        self.a = _conv(ch, ch, dilation)
        self.b = _conv(ch, ch, dilation)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(x + self.b(F.relu(self.a(x))))


class SocialUNet(nn.Module):
    """Our default: a small U-Net that never convolves at full resolution.

    The 120×120 input (points and Gaussian renderings of people and goal) is folded into 30×30
    cells of 4×4 (pixel unshuffle), so sub-cell positions survive; features go down to 15×15 and
    8×8, where residual blocks see the whole 24 m grid (a queue of 15 people is ≈ 22 m long); the
    decoder comes back to 30×30 with skip connections and unfolds 16 logits per cell into the
    120×120 map.

    Args:
        widths: channels at 30×30, 15×15 and 8×8.
        blocks: dilations of the residual blocks at 8×8.
    """

    def __init__(
        self,
        widths: tuple[int, int, int] = (16, 32, 64),
        blocks: tuple[int, ...] = (1, 1, 1),
    ) -> None:
        super().__init__()
        c1, c2, c3 = widths
        self.fold = nn.Conv2d(INPUT_CHANNELS * 16, c1, 1)
        self.stem = _conv(c1, c1)
        self.down1 = nn.Conv2d(c1, c2, 3, stride=2, padding=1)  # 30 → 15
        self.enc2 = _conv(c2, c2)
        self.down2 = nn.Conv2d(c2, c3, 3, stride=2, padding=1)  # 15 → 8
        self.mid = nn.Sequential(*(_Block(c3, d) for d in blocks))
        self.up2 = nn.Conv2d(c3, c2, 1)
        self.dec2 = _conv(c2, c2)
        self.up1 = nn.Conv2d(c2, c1, 1)
        self.dec1 = _conv(c1, c1)
        self.head = nn.Conv2d(c1, 16, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # the fold is a 1×1 convolution of the 4×4-unshuffled input, computed as the 4×4 stride-4
        # convolution it equals (same parameters: unshuffled channel c·16 + 4i + j is input
        # channel c at offset (i, j)); pixel_unshuffle of a channels-last batch cost a fifth of
        # a CPU training step
        c1 = self.fold.out_channels
        fold = self.fold.weight.view(c1, INPUT_CHANNELS, 4, 4)
        h1 = F.relu(self.stem(F.relu(F.conv2d(x, fold, self.fold.bias, stride=4))))
        h2 = F.relu(self.enc2(F.relu(self.down1(h1))))
        h3 = self.mid(F.relu(self.down2(h2)))
        u2 = F.interpolate(self.up2(h3), size=h2.shape[-2:], mode="bilinear", align_corners=False)
        d2 = F.relu(self.dec2(F.relu(u2 + h2)))
        u1 = F.interpolate(self.up1(d2), size=h1.shape[-2:], mode="bilinear", align_corners=False)
        d1 = F.relu(self.dec1(F.relu(u1 + h1)))
        return F.pixel_shuffle(self.head(d1), 4)


ARCHS = {"paper": PaperNet, "sunet": SocialUNet}


def build(arch: str) -> nn.Module:
    """A fresh network by name (one of ``ARCHS``)."""
    if arch not in ARCHS:
        msg = f"unknown architecture {arch!r}; choose one of {', '.join(ARCHS)}"
        raise ValueError(msg)
    return ARCHS[arch]()


def count_parameters(net: nn.Module) -> int:
    """Number of learnable parameters."""
    return sum(p.numel() for p in net.parameters() if p.requires_grad)
