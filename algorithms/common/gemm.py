"""The matrix products of SAC's update kernels (`algorithms.common.sac_kernels`), and which library
computes them.

torch multiplies float32 matrices on CPU with MKL. MKL picks its code path by the CPU's vendor as
well as its instruction set, and on an AMD EPYC with AVX-512 it runs a 256×256×256 product at
about half the speed of oneDNN (the library torch also ships, for its compiled CPU code):
~390 µs against ~190 µs on one thread, and 2.5x for a critic layer with its bias and ReLU fused
into the product (docs/performance.md, "SAC's matrix products through oneDNN"). So, where torch's
kernels are AVX-512 and torch has oneDNN's fused linear op, the products of at least
`ONEDNN_MIN_DIM` in every dimension go to oneDNN; smaller ones (the input layer, the heads) stay
with MKL, which is faster there. The choice depends only on the CPU's instruction set (a part of
each run's recorded `numerics` platform), never on a timing, so a seeded run gives the same bytes
on every run on one platform. On AVX2, where oneDNN was not measured faster, everything stays
with MKL (the numbers there are unchanged).
"""

from __future__ import annotations

import torch

ONEDNN_MIN_DIM = 64
"""The smallest dimension (rows, inner, columns) of a product sent to oneDNN."""


def onednn_wanted() -> bool:
    """Whether this process sends the large products to oneDNN: torch's CPU kernels are AVX-512
    and torch has oneDNN's fused linear op (`torch.ops.mkldnn._linear_pointwise`)."""
    if not torch.backends.mkldnn.is_available():
        return False
    if torch.backends.cpu.get_cpu_capability() != "AVX512":
        return False
    return hasattr(torch.ops.mkldnn, "_linear_pointwise")


class Gemm:
    """`matmul` and `linear` into given output buffers, through oneDNN or MKL by shape.

    Both take 2-D operands or 3-D batches (one product per leading index, as `bmm`), float32 on
    CPU for oneDNN; anything else goes to torch's own ops, which give what the kernels computed
    before this module existed.
    """

    def __init__(self, use_onednn: bool | None = None) -> None:
        self.use_onednn = onednn_wanted() if use_onednn is None else use_onednn
        """Whether large products go to oneDNN (default: `onednn_wanted()`)."""

    def _onednn(self, a: torch.Tensor, b: torch.Tensor) -> bool:
        if not self.use_onednn or a.dtype != torch.float32 or a.device.type != "cpu":
            return False
        return min(a.shape[-2], a.shape[-1], b.shape[-1]) >= ONEDNN_MIN_DIM

    def matmul(self, a: torch.Tensor, b: torch.Tensor, out: torch.Tensor) -> torch.Tensor:
        """out ← a @ b (`mm`, or `bmm` for 3-D operands); returns `out`."""
        if not self._onednn(a, b):
            return torch.bmm(a, b, out=out) if a.dim() == 3 else torch.mm(a, b, out=out)
        return _onednn_into(a, b, None, None, out)

    def linear(
        self,
        a: torch.Tensor,
        b: torch.Tensor,
        bias: torch.Tensor,
        slope: float | None,
        out: torch.Tensor,
    ) -> torch.Tensor:
        """out ← act(a @ b + bias), act the leaky ReLU of `slope` (0: ReLU; None: none), with
        `bias` of shape `[out]` for 2-D operands and `[E, 1, out]` for batches; returns `out`."""
        if not self._onednn(a, b):
            if a.dim() == 3:
                torch.baddbmm(bias, a, b, out=out)
            else:
                torch.addmm(bias, a, b, out=out)
            if slope == 0.0:
                torch.relu_(out)
            elif slope is not None:
                torch.nn.functional.leaky_relu_(out, slope)
            return out
        return _onednn_into(a, b, bias, slope, out)


def _onednn_into(
    a: torch.Tensor,
    b: torch.Tensor,
    bias: torch.Tensor | None,
    slope: float | None,
    out: torch.Tensor,
) -> torch.Tensor:
    """out ← act(a @ b + bias) through oneDNN, one call per member of a 3-D batch (its op has no
    `out=`, so each result is copied in); `bias` `[out]`, or `[E, 1, out]` for batches."""
    if a.dim() == 2:
        return out.copy_(_onednn_linear(a, b, bias, slope))
    for e in range(a.shape[0]):
        member_bias = None if bias is None else bias[e, 0]
        out[e].copy_(_onednn_linear(a[e], b[e], member_bias, slope))
    return out


def _onednn_linear(
    a: torch.Tensor, b: torch.Tensor, bias: torch.Tensor | None, slope: float | None
) -> torch.Tensor:
    """act(a @ b + bias) in one oneDNN call (its linear computes x @ wᵀ, so w is bᵀ: a view)."""
    scalars: list[float] = []
    if slope is None:
        attr = "none"
    elif slope == 0.0:
        attr = "relu"
    else:
        attr, scalars = "leaky_relu", [slope]
    return torch.ops.mkldnn._linear_pointwise(a, b.t(), bias, attr, scalars, "")
