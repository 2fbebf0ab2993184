"""Random network distillation (Burda et al. 2019): how familiar an input is.

A fixed, randomly initialised target network f and a predictor f̂ trained to match it on the
inputs seen so far; the prediction error e(x) = mean_j (f̂(x)_j − f(x)_j)² is small on inputs like
those trained on and large on novel ones. DSR feeds it (state, skill) pairs.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from algorithms.common.networks import mlp
from algorithms.common.numpy_mlp import NumpyMLP


class RND(nn.Module):
    """Target and predictor MLPs (ReLU) of the same shape; only the predictor learns. The
    target's output layer is multiplied by `target_scale`, which sets the scale of the errors."""

    error_scale: torch.Tensor

    def __init__(
        self, in_dim: int, hidden_sizes: Sequence[int], out_dim: int, target_scale: float = 1.0
    ) -> None:
        super().__init__()
        self.target = mlp(in_dim, hidden_sizes, out_dim).requires_grad_(False)
        self.predictor = mlp(in_dim, hidden_sizes, out_dim)
        output = self.target[-1]
        assert isinstance(output, nn.Linear)
        with torch.no_grad():
            output.weight.mul_(target_scale)
            output.bias.mul_(target_scale)
        # A reference error that users may divide by (`calibrate`); a buffer, so checkpoints
        # keep it.
        self.register_buffer("error_scale", torch.ones(()))

    @torch.no_grad()
    def calibrate(self, x: torch.Tensor) -> float:
        """Set `error_scale` to the mean error on the rows of x (at least 1e-12); returns it."""
        scale = max(float(self.error(x).mean()), 1e-12)
        self.error_scale.fill_(scale)  # in place: the registered buffer
        return scale

    def error(self, x: torch.Tensor) -> torch.Tensor:
        """e(x) per row (differentiable in the predictor)."""
        with torch.no_grad():
            target = self.target(x)
        return (self.predictor(x) - target).square().mean(-1)

    def fit(
        self,
        x: torch.Tensor,
        optimizer: torch.optim.Optimizer,
        epochs: int,
        batch_size: int,
        rng: np.random.Generator,
    ) -> float:
        """`epochs` shuffled passes of minibatch steps on mean e(x) over the rows of x; returns
        the mean error of the first pass (before most of its steps)."""
        first_pass: list[float] = []
        for epoch in range(epochs):
            order = torch.as_tensor(rng.permutation(len(x)), device=x.device)
            for start in range(0, len(x), batch_size):
                loss = self.error(x[order[start : start + batch_size]]).mean()
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()
                if epoch == 0:
                    first_pass.append(float(loss.detach()))
        return float(np.mean(first_pass)) if first_pass else float("nan")


def refinement_weight(error: np.ndarray | float, c: float, k: float) -> np.ndarray:
    """DSR's map from the RND error to the weight of the action increment (our reading of the
    paper's two-parameter mapping): w = 1 / (1 + exp(−k·(e − c))). With k < 0 it falls from 1
    (well-explored, e ≪ c) to 0 (novel, e ≫ c), and is ½ at e = c. (Written as
    ½·(1 + tanh(k·(e − c)/2)), the same function without overflow.)"""
    return 0.5 * (1.0 + np.tanh(0.5 * k * (np.asarray(error, dtype=np.float64) - c)))


class NumpyRND:
    """Numpy copies of an `RND`'s two networks, for the error of one row at a time."""

    def __init__(self, rnd: RND) -> None:
        self.target = NumpyMLP.from_torch(rnd.target)
        self.predictor = NumpyMLP.from_torch(rnd.predictor)
        self.error_scale = float(rnd.error_scale)

    def error(self, x: np.ndarray) -> float:
        return float(np.mean(np.square(self.predictor(x) - self.target(x))))
