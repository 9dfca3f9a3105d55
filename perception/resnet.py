"""ResNet-50 in plain torch, loading torchvision-format checkpoints (no torchvision needed)."""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

from reasoner.errors import InvalidInput


def build_resnet50() -> Any:
    """An untrained ResNet-50 (torchvision layout) whose forward returns pooled 2048-d features."""
    from torch import nn

    class Bottleneck(nn.Module):
        expansion = 4

        def __init__(self, inplanes: int, planes: int, stride: int, downsample: Any) -> None:
            super().__init__()
            self.conv1 = nn.Conv2d(inplanes, planes, 1, bias=False)
            self.bn1 = nn.BatchNorm2d(planes)
            self.conv2 = nn.Conv2d(planes, planes, 3, stride=stride, padding=1, bias=False)
            self.bn2 = nn.BatchNorm2d(planes)
            self.conv3 = nn.Conv2d(planes, planes * 4, 1, bias=False)
            self.bn3 = nn.BatchNorm2d(planes * 4)
            self.relu = nn.ReLU(inplace=True)
            self.downsample = downsample

        def forward(self, x: Any) -> Any:
            idt = x if self.downsample is None else self.downsample(x)
            out = self.relu(self.bn1(self.conv1(x)))
            out = self.relu(self.bn2(self.conv2(out)))
            return self.relu(self.bn3(self.conv3(out)) + idt)

    class ResNet50(nn.Module):
        dim = 2048

        def __init__(self) -> None:
            super().__init__()
            self.conv1 = nn.Conv2d(3, 64, 7, stride=2, padding=3, bias=False)
            self.bn1 = nn.BatchNorm2d(64)
            self.relu = nn.ReLU(inplace=True)
            self.maxpool = nn.MaxPool2d(3, stride=2, padding=1)
            inplanes = 64
            for i, (planes, blocks, stride) in enumerate(
                ((64, 3, 1), (128, 4, 2), (256, 6, 2), (512, 3, 2)), 1
            ):
                layers = []
                for b in range(blocks):
                    s = stride if b == 0 else 1
                    down = None
                    if b == 0 and (s != 1 or inplanes != planes * 4):
                        down = nn.Sequential(
                            nn.Conv2d(inplanes, planes * 4, 1, stride=s, bias=False),
                            nn.BatchNorm2d(planes * 4),
                        )
                    layers.append(Bottleneck(inplanes, planes, s, down))
                    inplanes = planes * 4
                setattr(self, f"layer{i}", nn.Sequential(*layers))

        def forward(self, x: Any) -> Any:
            x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
            for i in range(1, 5):
                x = getattr(self, f"layer{i}")(x)
            return x.mean(dim=(2, 3))

    return ResNet50()


def resnet50_features(checkpoint: Path) -> Any:
    """:func:`build_resnet50` with the weights of a torchvision-format ``checkpoint``."""
    import torch

    net = build_resnet50()
    try:
        state = torch.load(checkpoint, map_location="cpu", weights_only=True)
    except (OSError, RuntimeError, ValueError, pickle.UnpicklingError) as exc:
        raise InvalidInput(f"cannot read ResNet-50 checkpoint {checkpoint}: {exc}") from None
    state = state.get("state_dict", state) if isinstance(state, dict) else state
    state = {k.removeprefix("module."): v for k, v in state.items() if not k.startswith("fc.")}
    missing, unexpected = net.load_state_dict(state, strict=False)
    if missing or unexpected:
        raise InvalidInput(
            f"{checkpoint} is not a ResNet-50 state dict "
            f"(missing {len(missing)}, unexpected {len(unexpected)})"
        )
    return net
