"""`NumpyMLP`: a frozen numpy copy of a small torch MLP, for acting one row at a time.

At batch size 1 a torch MLP spends nearly all its time in per-op dispatch (a few µs per layer and
activation); the same 64-wide network in numpy takes about a microsecond per layer. The on-policy
hierarchical algorithms run three such networks at every env step (decoder, residual, RND), where
that overhead would cost more than the env step itself. Their weights change only at updates, so
the algorithms rebuild the copies then; training (backward passes) stays in torch.

Supported layers: `nn.Linear`, `nn.BatchNorm1d` in eval mode (folded into the preceding linear
layer), and the activations `nn.Tanh`, `nn.ReLU`, `nn.LeakyReLU`, `nn.Identity`.
"""

from __future__ import annotations

import numpy as np
from torch import nn


class NumpyMLP:
    """y = f_L(... f_1(x W_1 + b_1) ...) for one row x (1-d) or a batch (2-d), in float32."""

    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray, str, float]]) -> None:
        """`layers`: (weight [in, out], bias [out], activation name, LeakyReLU slope)."""
        self.layers = layers

    @classmethod
    def from_torch(cls, module: nn.Module) -> NumpyMLP:
        """A copy of an `nn.Sequential` MLP (nested Sequentials are flattened)."""
        layers: list[tuple[np.ndarray, np.ndarray, str, float]] = []
        for layer in _flatten(module):
            if isinstance(layer, nn.Linear):
                weight = layer.weight.detach().cpu().double().numpy().T
                bias = (
                    layer.bias.detach().cpu().double().numpy()
                    if layer.bias is not None
                    else np.zeros(layer.out_features)  # a Linear before BatchNorm may have none
                )
                layers.append((weight, bias, "identity", 0.0))
            elif isinstance(layer, nn.BatchNorm1d):
                if layer.training or layer.running_mean is None or layer.running_var is None:
                    raise ValueError("only eval-mode BatchNorm1d with running statistics folds")
                weight, bias, activation, slope = layers[-1]
                scale = (layer.running_var.double() + layer.eps).rsqrt().cpu().numpy()
                shift = -layer.running_mean.double().cpu().numpy() * scale
                if layer.affine:
                    gamma = layer.weight.detach().double().cpu().numpy()
                    scale, shift = scale * gamma, shift * gamma + layer.bias.detach().cpu().numpy()
                layers[-1] = (weight * scale, bias * scale + shift, activation, slope)
            elif isinstance(layer, nn.Tanh | nn.ReLU | nn.LeakyReLU | nn.Identity):
                if isinstance(layer, nn.Identity):
                    continue
                weight, bias, activation, slope = layers[-1]
                if activation != "identity":
                    raise ValueError("two activations in a row")
                name = type(layer).__name__.lower()
                slope = float(layer.negative_slope) if isinstance(layer, nn.LeakyReLU) else 0.0
                if not 0.0 <= slope <= 1.0:
                    raise ValueError(f"LeakyReLU slope {slope} outside [0, 1]")
                layers[-1] = (weight, bias, name, slope)
            else:
                raise TypeError(f"NumpyMLP cannot copy a {type(layer).__name__} layer")
        # Row-major [in, out] weights: numpy's one-row matmul reads them ~25% faster than the
        # column-major transpose of torch's [out, in] layout.
        return cls(
            [
                (np.ascontiguousarray(w, np.float32), b.astype(np.float32), a, s)
                for w, b, a, s in layers
            ]
        )

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float32)
        for weight, bias, activation, slope in self.layers:
            x = activate(x @ weight + bias, activation, slope)
        return x


def activate(x: np.ndarray, activation: str, slope: float = 0.0) -> np.ndarray:
    """The activation `activation` ("identity", "tanh", "relu" or "leakyrelu" with `slope`)."""
    if activation == "tanh":
        return np.tanh(x)
    if activation == "relu":
        return np.maximum(x, 0.0)
    if activation == "leakyrelu":
        return np.maximum(x, slope * x)  # = where(x > 0, x, slope·x), exactly, for 0 <= slope <= 1
    return x


def _flatten(module: nn.Module) -> list[nn.Module]:
    if isinstance(module, nn.Sequential):
        return [leaf for child in module for leaf in _flatten(child)]
    return [module]
