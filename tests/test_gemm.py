"""`algorithms.common.gemm`: SAC's update products through oneDNN give torch's results to float32
rounding, small products and other dtypes stay with torch's own ops bit for bit, the route is
chosen by the CPU's instruction set alone, and a seeded update through oneDNN repeats byte for
byte."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from algorithms.common import gemm as gemm_module
from algorithms.common.gemm import ONEDNN_MIN_DIM, Gemm
from algorithms.common.sac_core import SACCore
from algorithms.common.sac_kernels import SACKernels
from tests.helpers import assert_sac_close, random_sac_batch

needs_onednn = pytest.mark.skipif(
    not (torch.backends.mkldnn.is_available() and hasattr(torch.ops.mkldnn, "_linear_pointwise")),
    reason="this torch has no oneDNN linear op",
)


def _operands(batched: bool, m: int, k: int, n: int) -> tuple[torch.Tensor, torch.Tensor]:
    gen = torch.Generator().manual_seed(0)
    lead = (2,) if batched else ()
    return torch.randn(*lead, m, k, generator=gen), torch.randn(*lead, k, n, generator=gen)


@needs_onednn
@pytest.mark.parametrize("batched", [False, True])
@pytest.mark.parametrize("transposed", [False, True])
def test_onednn_products_match_torch_to_float_rounding(batched: bool, transposed: bool) -> None:
    a, b = _operands(batched, 96, 80, 72)
    if transposed:  # the backward passes hand transposed views
        a = a.transpose(-1, -2).contiguous().transpose(-1, -2)
        b = b.transpose(-1, -2).contiguous().transpose(-1, -2)
    expected = a @ b
    got = Gemm(use_onednn=True).matmul(a, b, torch.empty_like(expected))
    torch.testing.assert_close(got, expected, rtol=1e-5, atol=1e-4)


@needs_onednn
@pytest.mark.parametrize("batched", [False, True])
@pytest.mark.parametrize("slope", [None, 0.0, 0.2])
def test_onednn_linear_matches_torch_with_its_activation(
    batched: bool, slope: float | None
) -> None:
    a, b = _operands(batched, 64, 128, 96)
    bias = torch.randn(2, 1, 96) if batched else torch.randn(96)
    expected = a @ b + bias
    if slope is not None:
        expected = torch.nn.functional.leaky_relu(expected, slope)
    got = Gemm(use_onednn=True).linear(a, b, bias, slope, torch.empty_like(expected))
    torch.testing.assert_close(got, expected, rtol=1e-5, atol=1e-4)


@pytest.mark.parametrize("use_onednn", [False, True])
@pytest.mark.parametrize("shape", [(256, 3, 256), (256, 256, 2), (ONEDNN_MIN_DIM - 1, 128, 128)])
def test_small_products_are_torchs_own_bit_for_bit(
    use_onednn: bool, shape: tuple[int, int, int]
) -> None:
    a, b = _operands(False, *shape)
    bias = torch.randn(shape[2])
    got = Gemm(use_onednn=use_onednn).matmul(a, b, torch.empty(shape[0], shape[2]))
    assert torch.equal(got, torch.mm(a, b))
    got = Gemm(use_onednn=use_onednn).linear(a, b, bias, 0.0, torch.empty(shape[0], shape[2]))
    assert torch.equal(got, torch.relu(torch.addmm(bias, a, b)))


def test_without_onednn_every_product_is_torchs_own_bit_for_bit() -> None:
    a, b = _operands(True, 256, 256, 256)
    bias = torch.randn(2, 1, 256)
    route = Gemm(use_onednn=False)
    assert torch.equal(route.matmul(a, b, torch.empty(2, 256, 256)), torch.bmm(a, b))
    got = route.linear(a, b, bias, 0.1, torch.empty(2, 256, 256))
    assert torch.equal(got, torch.nn.functional.leaky_relu(torch.baddbmm(bias, a, b), 0.1))
    doubles = Gemm(use_onednn=True)  # float64 is never sent to oneDNN
    a64, b64 = a.double(), b.double()
    assert torch.equal(doubles.matmul(a64, b64, torch.empty_like(a64)), torch.bmm(a64, b64))


def test_the_route_is_chosen_by_the_instruction_set(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(torch.backends.cpu, "get_cpu_capability", lambda: "AVX2")
    assert not gemm_module.onednn_wanted() and not Gemm().use_onednn
    monkeypatch.setattr(torch.backends.cpu, "get_cpu_capability", lambda: "AVX512")
    monkeypatch.setattr(torch.backends.mkldnn, "is_available", lambda: False)
    assert not gemm_module.onednn_wanted()


def _core(use_onednn: bool) -> SACCore:
    torch.manual_seed(0)
    core = SACCore(4, -np.ones(2), np.ones(2), hidden_sizes=(96, 128), seed=1)
    core.kernels = SACKernels(gemm=Gemm(use_onednn=use_onednn))
    return core


def _updates(core: SACCore, n: int = 3) -> list[dict[str, float]]:
    gen = torch.Generator().manual_seed(2)
    infos = [core.update(random_sac_batch(gen, 80, 4, 2), True) for _ in range(n)]
    assert all(info is not None for info in infos)
    return infos  # type: ignore[return-value]


@needs_onednn
def test_sac_updates_through_onednn_match_the_mkl_route() -> None:
    fast, reference = _core(True), _core(False)
    for step, (got, expected) in enumerate(zip(_updates(fast), _updates(reference), strict=True)):
        for key, value in expected.items():
            assert_sac_close(
                torch.as_tensor(got[key]), torch.as_tensor(value), f"update {step}: {key}"
            )
    for key in ("actor", "critic", "critic_target"):
        a, b = fast.state_dict()[key], reference.state_dict()[key]
        for name in b:
            assert_sac_close(a[name], b[name], f"{key}.{name}")


@needs_onednn
def test_a_seeded_update_through_onednn_repeats_byte_for_byte() -> None:
    first, second = _core(True), _core(True)
    assert _updates(first) == _updates(second)
    for key in ("actor", "critic", "critic_target"):
        a, b = first.state_dict()[key], second.state_dict()[key]
        assert all(torch.equal(a[name], b[name]) for name in b), key
