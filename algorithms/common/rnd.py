"""Random network distillation (Burda et al. 2019): how familiar an input is.

A fixed, randomly initialised target network f and a predictor f̂ trained to match it on the
inputs seen so far; the prediction error e(x) = mean_j (f̂(x)_j − f(x)_j)² is small on inputs like
those trained on and large on novel ones. DSR feeds it (state, skill) pairs.

As in Burda et al., the first `norm_dim` input entries (the observation) can be whitened with
running statistics and clipped to ±`clip` before both networks: `update_input_stats` folds in a
batch (the owner calls it at update time, so acting between updates sees a fixed snapshot); the
statistics are buffers, so checkpoints keep them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from algorithms.common.networks import mlp
from algorithms.common.numpy_mlp import NumpyMLP, activate

INPUT_VAR_EPS = 1e-8
"""Added to the running variance before its square root (ours: a constant input entry, e.g. an
untouched object's position, would otherwise divide by zero)."""


class RND(nn.Module):
    """Target and predictor MLPs (ReLU) of the same shape; only the predictor learns. The
    target's output layer is multiplied by `target_scale`, which sets the scale of the errors.
    With `norm_dim` > 0 the first `norm_dim` input entries are normalised by running statistics
    (mean 0, variance 1 until the first `update_input_stats`) and clipped to ±`clip`."""

    error_scale: torch.Tensor
    calibrated: torch.Tensor
    input_mean: torch.Tensor
    input_var: torch.Tensor
    input_count: torch.Tensor

    def __init__(
        self,
        in_dim: int,
        hidden_sizes: Sequence[int],
        out_dim: int,
        target_scale: float = 1.0,
        norm_dim: int = 0,
        clip: float = 5.0,
    ) -> None:
        super().__init__()
        if not 0 <= norm_dim <= in_dim:
            raise ValueError(f"norm_dim {norm_dim} outside [0, {in_dim}]")
        self.target = mlp(in_dim, hidden_sizes, out_dim).requires_grad_(False)
        self.predictor = mlp(in_dim, hidden_sizes, out_dim)
        output = self.target[-1]
        assert isinstance(output, nn.Linear)
        with torch.no_grad():
            output.weight.mul_(target_scale)
            output.bias.mul_(target_scale)
        # A reference error that users may divide by (`calibrate`), and whether it was set; buffers,
        # so checkpoints keep them.
        self.register_buffer("error_scale", torch.ones(()))
        self.register_buffer("calibrated", torch.zeros((), dtype=torch.bool))
        # Running input statistics (float64), started as baselines' RunningMeanStd does
        # (mean 0, variance 1, a count of 1e-4).
        self.norm_dim, self.clip = norm_dim, float(clip)
        self.register_buffer("input_mean", torch.zeros(norm_dim, dtype=torch.float64))
        self.register_buffer("input_var", torch.ones(norm_dim, dtype=torch.float64))
        self.register_buffer("input_count", torch.full((), 1e-4, dtype=torch.float64))

    @torch.no_grad()
    def calibrate(self, x: torch.Tensor) -> float:
        """Set `error_scale` to the mean error on the rows of x (at least 1e-12) and mark the RND
        calibrated; returns the scale."""
        scale = max(float(self.error(x).mean()), 1e-12)
        self.error_scale.fill_(scale)  # in place: the registered buffers
        self.calibrated.fill_(True)
        return scale

    @torch.no_grad()
    def update_input_stats(self, s: torch.Tensor) -> None:
        """Fold the rows of s (…, norm_dim) into the running mean and variance (Chan et al.'s
        parallel update, as RunningMeanStd)."""
        if self.norm_dim == 0 or len(s) == 0:
            return
        s = s.reshape(-1, self.norm_dim).double()
        n = float(len(s))
        batch_mean, batch_var = s.mean(0), s.var(0, unbiased=False)
        count = self.input_count.clone()
        total = count + n
        delta = batch_mean - self.input_mean
        m2 = self.input_var * count + batch_var * n + delta.square() * count * n / total
        self.input_mean.add_(delta * n / total)
        self.input_var.copy_(m2 / total)
        self.input_count.copy_(total)

    def input_std(self) -> torch.Tensor:
        """sqrt(running variance + `INPUT_VAR_EPS`), float32."""
        return (self.input_var + INPUT_VAR_EPS).sqrt().float()

    def normalize_input(self, x: torch.Tensor) -> torch.Tensor:
        """x with its first `norm_dim` entries whitened and clipped (x itself if norm_dim = 0)."""
        if self.norm_dim == 0:
            return x
        s = (x[..., : self.norm_dim] - self.input_mean.float()) / self.input_std()
        return torch.cat([s.clamp(-self.clip, self.clip), x[..., self.norm_dim :]], -1)

    def error(self, x: torch.Tensor) -> torch.Tensor:
        """e(x) per row (differentiable in the predictor); x is the raw input."""
        x = self.normalize_input(x)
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
    """Numpy copies of an `RND`'s two networks and input statistics, for the error of one row at
    a time (a snapshot: later updates of the `RND` do not change it).

    DSR asks for an error at every env step, so both networks run as one: their first layers
    (same input) as one matmul of the concatenated weights, the later ones as a batched matmul of
    the stacked weights. Each output entry is the same dot product as in the separate networks;
    `tests/test_hierarchical.py` checks the errors against `NumpyMLP` copies run one by one.
    """

    def __init__(self, rnd: RND) -> None:
        self.target = NumpyMLP.from_torch(rnd.target)
        self.predictor = NumpyMLP.from_torch(rnd.predictor)
        self.error_scale = float(rnd.error_scale)
        self.norm_dim, self.clip = rnd.norm_dim, rnd.clip
        self.input_mean = rnd.input_mean.float().cpu().numpy()
        self.input_std = rnd.input_std().cpu().numpy()
        pairs = list(zip(self.target.layers, self.predictor.layers, strict=True))
        (w_t, b_t, act, slope), (w_p, b_p, act_p, _) = pairs[0]
        assert act == act_p, "target and predictor have the same architecture"
        self.first = (np.concatenate([w_t, w_p], 1), np.concatenate([b_t, b_p]), act, slope)
        self.width = w_t.shape[1]
        self.rest = [
            (np.stack([w, w_p]), np.stack([b, b_p])[:, None, :], act, slope)
            for (w, b, act, slope), (w_p, b_p, _, _) in pairs[1:]
        ]

    def normalize_input(self, x: np.ndarray) -> np.ndarray:
        """`RND.normalize_input` for one row (float32)."""
        x = np.asarray(x, dtype=np.float32)
        if self.norm_dim == 0:
            return x
        s = (x[: self.norm_dim] - self.input_mean) / self.input_std
        # np.minimum/np.maximum: np.clip's result without its dispatch overhead.
        s = np.minimum(np.maximum(s, -self.clip), self.clip)
        return np.concatenate([s, x[self.norm_dim :]])

    def error(self, x: np.ndarray) -> float:
        """mean_j (predictor(x)_j − target(x)_j)² for one raw row x."""
        weight, bias, activation, slope = self.first
        h = activate(self.normalize_input(x) @ weight + bias, activation, slope)
        h = h.reshape(2, 1, self.width)  # [target, predictor] rows
        for weight, bias, activation, slope in self.rest:
            h = activate(np.matmul(h, weight) + bias, activation, slope)
        diff = h[1, 0] - h[0, 0]
        # np.mean's own float32 reduction and division, without its dispatch overhead.
        return float(np.add.reduce(diff * diff) / diff.shape[0])
