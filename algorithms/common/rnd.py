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
from algorithms.common.numpy_mlp import NumpyMLP, activate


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
    """Numpy copies of an `RND`'s two networks, for the error of one row at a time.

    DSR asks for an error at every env step, so both networks run as one: their first layers
    (same input) as one matmul of the concatenated weights, the later ones as a batched matmul of
    the stacked weights. Each output entry is the same dot product as in the separate networks;
    `tests/test_hierarchical.py` checks the errors against `NumpyMLP` copies run one by one.
    """

    def __init__(self, rnd: RND) -> None:
        self.target = NumpyMLP.from_torch(rnd.target)
        self.predictor = NumpyMLP.from_torch(rnd.predictor)
        self.error_scale = float(rnd.error_scale)
        pairs = list(zip(self.target.layers, self.predictor.layers, strict=True))
        (w_t, b_t, act, slope), (w_p, b_p, act_p, _) = pairs[0]
        assert act == act_p, "target and predictor have the same architecture"
        self.first = (np.concatenate([w_t, w_p], 1), np.concatenate([b_t, b_p]), act, slope)
        self.width = w_t.shape[1]
        self.rest = [
            (np.stack([w, w_p]), np.stack([b, b_p])[:, None, :], act, slope)
            for (w, b, act, slope), (w_p, b_p, _, _) in pairs[1:]
        ]

    def error(self, x: np.ndarray) -> float:
        """mean_j (predictor(x)_j − target(x)_j)² for one row x."""
        weight, bias, activation, slope = self.first
        h = activate(np.asarray(x, dtype=np.float32) @ weight + bias, activation, slope)
        h = h.reshape(2, 1, self.width)  # [target, predictor] rows
        for weight, bias, activation, slope in self.rest:
            h = activate(np.matmul(h, weight) + bias, activation, slope)
        diff = h[1, 0] - h[0, 0]
        # np.mean's own float32 reduction and division, without its dispatch overhead.
        return float(np.add.reduce(diff * diff) / diff.shape[0])
