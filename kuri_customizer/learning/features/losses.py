"""Pure loss functions of CLEA and its reconstruction variants.

Every function returns one value per sample (shape (B,)); callers reduce, so a distributed run
can divide by the *global* batch size and match a single process exactly.
"""

from __future__ import annotations

import torch


def sq_dist(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Squared Euclidean distance d(x, y) = ||x − y||² per row.

    Args:
        x: shape (B, d).
        y: shape (B, d).

    Returns:
        Shape (B,).
    """
    return ((x - y) ** 2).sum(dim=-1)


def triplet_loss(
    anchor: torch.Tensor, positive: torch.Tensor, negative: torch.Tensor, *, margin: float
) -> torch.Tensor:
    """L_trip(A, P, N) = max(d(A, P) − d(A, N) + α, 0) per triplet (CLEA, eq. of the paper).

    Args:
        anchor: features, shape (B, d).
        positive: features, shape (B, d).
        negative: features, shape (B, d).
        margin: α ≥ 0.

    Returns:
        Shape (B,); zero where d(A, N) ≥ d(A, P) + α.
    """
    return torch.clamp(sq_dist(anchor, positive) - sq_dist(anchor, negative) + margin, min=0.0)


def symmetric_triplet_loss(
    anchor: torch.Tensor, positive: torch.Tensor, negative: torch.Tensor, *, margin: float
) -> torch.Tensor:
    """CLEA's symmetric loss L_trip(A, P, N) + L_trip(P, A, N), shape (B,).

    Swapping anchor and positive leaves it unchanged.
    """
    return triplet_loss(anchor, positive, negative, margin=margin) + triplet_loss(
        positive, anchor, negative, margin=margin
    )


def recon_loss(reconstruction: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean squared reconstruction error per sample.

    The mean over each sample's elements (not the sum) keeps the term on the scale of the
    triplet margins whatever the input size (the kinetic input has 150 values, the visual one
    12,288).

    Args:
        reconstruction: shape (B, ...).
        target: same shape.

    Returns:
        Shape (B,).
    """
    if reconstruction.shape != target.shape:
        raise ValueError(
            f"reconstruction shape {tuple(reconstruction.shape)} != {tuple(target.shape)}"
        )
    return ((reconstruction - target) ** 2).flatten(1).mean(dim=1)


def kl_loss(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL(N(μ, diag σ²) ‖ N(0, I)) per sample, averaged over the latent dimensions.

    The average over dimensions (rather than the sum) makes β mean the same at d = 8 and 128.

    Args:
        mu: shape (B, d).
        logvar: log σ², shape (B, d).

    Returns:
        Shape (B,), ≥ 0, zero only at μ = 0, σ = 1.
    """
    return 0.5 * (torch.exp(logvar) + mu**2 - 1.0 - logvar).mean(dim=-1)


def listwise_nce_loss(scores: torch.Tensor, valid: torch.Tensor | None = None) -> torch.Tensor:
    """Listwise InfoNCE of an explored item against the items shown beside it, shape (B,).

    Column 0 of ``scores`` is the explored item's score, columns 1.. the ignored items' of the
    same presented set: the loss is −log softmax(scores)[0], the cross-entropy of "which of
    these was tried". Unlike the triplet loss it asks nothing of two explored items (that
    they be alike), only that what was tried outscores what was passed over.

    Args:
        scores: shape (B, 1 + M), e.g. cos(z_item, q_signal) / τ.
        valid: optional (B, 1 + M) bool; False columns (padding) are left out of the softmax.

    Returns:
        Shape (B,), ≥ 0.
    """
    if valid is not None:
        scores = scores.masked_fill(~valid, float("-inf"))
    return -torch.log_softmax(scores, dim=1)[:, 0]
