"""Feature networks per modality: an encoder Φ (mean, and log-variance for the VAE variants)
and an optional decoder for the reconstruction variants.

- visual and auditory: three conv layers (kernel sizes 16, 8, 4, strides 4, 2, 2; group norm +
  leaky ReLU) then a 3-layer MLP. Group norm rather than the paper's batch norm: it normalizes
  each sample on its own, so a feature never depends on what else is in the batch and a
  distributed run (gradients averaged over processes) equals one process exactly.
- kinetic: bidirectional 2-layer GRU, hidden 64, zero initial state (the reference code drew a
  random one at every call, which made its features stochastic), then a 2-layer MLP.

Input shapes (see :mod:`kuri_customizer.learning.features.inputs`): visual (12, 32, 32) = 4 RGB frames,
auditory (1, 64, 64) log-mel, kinetic (50, 3) normalized joint angles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from kuri_customizer.errors import ValidationError
from kuri_customizer.names import Modality

DIMS = (8, 16, 32, 64, 128)
"""Feature sizes of the paper."""


@dataclass(frozen=True)
class MethodSpec:
    """What a training method optimizes."""

    triplet: bool
    """Uses the symmetric triplet loss on presented sets."""
    recon: bool
    """Has a decoder and a reconstruction loss."""
    vae: bool
    """Encodes a Gaussian and adds β·KL to N(0, I)."""


METHODS: dict[str, MethodSpec] = {
    "random": MethodSpec(triplet=False, recon=False, vae=False),
    "ae": MethodSpec(triplet=False, recon=True, vae=False),
    "vae": MethodSpec(triplet=False, recon=True, vae=True),
    "clea": MethodSpec(triplet=True, recon=False, vae=False),
    "clea+ae": MethodSpec(triplet=True, recon=True, vae=False),
    "clea+vae": MethodSpec(triplet=True, recon=True, vae=True),
}
"""The six methods: ``random`` is the untrained (seeded) encoder."""

MARGINS: dict[Modality, float] = {
    Modality.VISUAL: 0.1,
    Modality.AUDITORY: 0.1,
    Modality.KINETIC: 2.0,
}
"""The paper's triplet margins α."""

BETAS: dict[Modality, float] = {
    Modality.VISUAL: 1.0,
    Modality.AUDITORY: 10.0,
    Modality.KINETIC: 10.0,
}
"""The paper's KL weights β."""

INPUT_SHAPES: dict[Modality, tuple[int, ...]] = {
    Modality.VISUAL: (12, 32, 32),
    Modality.AUDITORY: (1, 64, 64),
    Modality.KINETIC: (50, 3),
}
"""Encoder input shape per modality (one item)."""


def method_spec(method: str) -> MethodSpec:
    """The spec of ``method``.

    Raises:
        ValidationError: unknown method.
    """
    if method not in METHODS:
        raise ValidationError(f"method: unknown {method!r}; expected one of {', '.join(METHODS)}")
    return METHODS[method]


def check_dim(dim: int) -> int:
    """``dim`` if it is a valid feature size (1-1024; the paper used 8-128)."""
    if not 1 <= int(dim) <= 1024:
        raise ValidationError(f"dim: must be 1-1024 (the paper used {DIMS}), got {dim}")
    return int(dim)


class _ConvTrunk(nn.Module):
    """Conv encoder trunk: (B, C, H, W) → (B, 256)."""

    def __init__(self, in_shape: tuple[int, ...]) -> None:
        super().__init__()
        c, h, w = in_shape
        layers: list[nn.Module] = []
        chans = (c, 32, 64, 64)
        for i, (k, s) in enumerate(((16, 4), (8, 2), (4, 2))):
            layers += [
                nn.Conv2d(chans[i], chans[i + 1], kernel_size=k, stride=s, padding=(k - s) // 2),
                nn.GroupNorm(8, chans[i + 1]),
                nn.LeakyReLU(0.2),
            ]
        self.conv = nn.Sequential(*layers)
        with torch.no_grad():
            flat = int(self.conv(torch.zeros(1, c, h, w)).numel())
        self.mlp = nn.Sequential(
            nn.Flatten(),
            nn.Linear(flat, 256),
            nn.LeakyReLU(0.2),
            nn.Linear(256, 256),
            nn.LeakyReLU(0.2),
        )
        self.out_features = 256

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.mlp(self.conv(x))


class _GRUTrunk(nn.Module):
    """Bidirectional 2-layer GRU over (B, T, 3) → (B, 128): last layer's final states."""

    def __init__(self, in_shape: tuple[int, ...], hidden: int = 64) -> None:
        super().__init__()
        self.gru = nn.GRU(
            input_size=in_shape[-1],
            hidden_size=hidden,
            num_layers=2,
            batch_first=True,
            bidirectional=True,
        )
        self.hidden = hidden
        self.mlp = nn.Sequential(nn.Linear(2 * hidden, 128), nn.LeakyReLU(0.2))
        self.out_features = 128

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h0 = torch.zeros(4, x.shape[0], self.hidden, dtype=x.dtype, device=x.device)
        _, h = self.gru(x, h0)  # h: (num_layers * 2, B, hidden)
        return self.mlp(torch.cat([h[-2], h[-1]], dim=-1))


class _ConvDecoder(nn.Module):
    """z (B, d) → (B, C, H, W) by a linear map to 4×4 and transposed convs doubling the size."""

    def __init__(self, dim: int, out_shape: tuple[int, ...]) -> None:
        super().__init__()
        c, h, _ = out_shape
        steps = int(round(math.log2(h / 4)))
        self.fc = nn.Sequential(nn.Linear(dim, 256), nn.LeakyReLU(0.2), nn.Linear(256, 64 * 16))
        layers: list[nn.Module] = []
        ch = 64
        for i in range(steps):
            nxt = c if i == steps - 1 else max(16, ch // 2)
            layers.append(nn.ConvTranspose2d(ch, nxt, kernel_size=4, stride=2, padding=1))
            if i < steps - 1:
                layers += [nn.GroupNorm(8, nxt), nn.LeakyReLU(0.2)]
            ch = nxt
        self.deconv = nn.Sequential(*layers)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.deconv(self.fc(z).view(-1, 64, 4, 4))


class _MLPDecoder(nn.Module):
    """z (B, d) → (B, T, 3)."""

    def __init__(self, dim: int, out_shape: tuple[int, ...]) -> None:
        super().__init__()
        self.out_shape = out_shape
        self.net = nn.Sequential(
            nn.Linear(dim, 128), nn.LeakyReLU(0.2), nn.Linear(128, 256), nn.LeakyReLU(0.2),
            nn.Linear(256, int(math.prod(out_shape))),
        )  # fmt: skip

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.net(z).view(-1, *self.out_shape)


class FeatureNet(nn.Module):
    """Encoder Φ of one modality (+ decoder and variance head when the method needs them).

    Args:
        modality: which input it reads.
        dim: feature size d.
        method: one of :data:`METHODS` (decides decoder and VAE head).
    """

    def __init__(self, modality: Modality, dim: int, method: str) -> None:
        super().__init__()
        self.modality = modality
        self.dim = check_dim(dim)
        self.method = method
        self.spec = method_spec(method)
        shape = INPUT_SHAPES[modality]
        self.trunk: nn.Module = (
            _GRUTrunk(shape) if modality is Modality.KINETIC else _ConvTrunk(shape)
        )
        width = int(self.trunk.out_features)  # type: ignore[arg-type]
        self.head = nn.Sequential(
            nn.Linear(width, 128), nn.LeakyReLU(0.2), nn.Linear(128, self.dim)
        )
        self.logvar_head: nn.Module | None = nn.Linear(width, self.dim) if self.spec.vae else None
        self.decoder: nn.Module | None = None
        if self.spec.recon:
            self.decoder = (
                _MLPDecoder(self.dim, shape)
                if modality is Modality.KINETIC
                else _ConvDecoder(self.dim, shape)
            )

    def forward(
        self, x: torch.Tensor, *, decode: bool = False, eps: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor | None]:
        """Encode a batch (and reconstruct it when ``decode``).

        Args:
            x: shape (B, *INPUT_SHAPES[modality]), float32.
            decode: also return the decoder's reconstruction of the code.
            eps: standard normal noise (B, d) for the VAE's reparameterized sample
                z = μ + σ·eps; None decodes μ.

        Returns:
            (μ (B, d), log σ² (B, d) or None, reconstruction (B, *input shape) or None);
            the features are μ.
        """
        h = self.trunk(x)
        mu = self.head(h)
        logvar = self.logvar_head(h).clamp(-10.0, 10.0) if self.logvar_head is not None else None
        recon = None
        if decode:
            z = mu
            if logvar is not None and eps is not None:
                z = mu + torch.exp(0.5 * logvar) * eps
            recon = self.decode(z)
        return mu, logvar, recon

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        """Reconstruct inputs from features ``z`` (B, d) → (B, *input shape)."""
        if self.decoder is None:
            raise RuntimeError(f"method {self.method!r} has no decoder")
        return self.decoder(z)

    @torch.no_grad()
    def embed(self, x: torch.Tensor, *, batch_size: int = 512) -> torch.Tensor:
        """Features of every row of ``x`` (N, *input shape) → (N, d), deterministic."""
        was = self.training
        self.eval()
        outs = [
            self.forward(x[i : i + batch_size].float())[0] for i in range(0, len(x), batch_size)
        ]
        self.train(was)
        if not outs:
            return torch.zeros(0, self.dim)
        return torch.cat(outs)


def make_net(modality: Modality, dim: int, method: str, *, seed: int) -> FeatureNet:
    """A freshly initialized network; the same ``seed`` gives the same weights."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed))
        return FeatureNet(modality, dim, method)


def count_parameters(net: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in net.parameters() if p.requires_grad)
