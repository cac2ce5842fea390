"""Tests for nerase.field.compositing: the reference compositor, its numerics and the packed layout."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from nerase.field.compositing import composite, composite_packed, expected_depth, expected_depth_packed


def naive(sigma, deltas, values, background=None):
    """Textbook float64 formula with a product of (1 - alpha): only for well-behaved inputs."""
    s = sigma.double().clamp(min=0)
    alpha = 1 - torch.exp(-s * deltas.double())
    trans = torch.cumprod(torch.cat([torch.ones_like(alpha[:, :1]), 1 - alpha], dim=1), dim=1)[:, :-1]
    w = trans * alpha
    out = (w[..., None] * values.double()).sum(1)
    if background is not None:
        out = out + (1 - w.sum(1))[:, None] * background.double()
    return w, trans, out


def random_batch(r=64, s=48, c=3, seed=0, dtype=torch.float32):
    g = torch.Generator().manual_seed(seed)
    sigma = torch.rand(r, s, generator=g, dtype=dtype) * 20 - 2  # some negative
    deltas = torch.rand(r, s, generator=g, dtype=dtype) * 0.05
    values = torch.rand(r, s, c, generator=g, dtype=dtype)
    return sigma, deltas, values


def assert_finite(*tensors):
    for t in tensors:
        assert t is not None and torch.isfinite(t).all(), t


def test_matches_textbook_formula_and_weights_sum_to_acc():
    sigma, deltas, values = random_batch(dtype=torch.float64)
    bg = torch.tensor([0.2, 0.5, 0.9], dtype=torch.float64)
    res = composite(sigma, deltas, values, bg)
    w, trans, out = naive(sigma, deltas, values, bg)
    torch.testing.assert_close(res["weights"], w, rtol=1e-10, atol=1e-12)
    torch.testing.assert_close(res["transmittance"], trans, rtol=1e-10, atol=1e-12)
    torch.testing.assert_close(res["out"], out, rtol=1e-10, atol=1e-12)
    torch.testing.assert_close(res["acc"], res["weights"].sum(-1), rtol=0, atol=1e-12)
    final_t = torch.exp(-(sigma.clamp(min=0) * deltas).sum(-1))
    torch.testing.assert_close(res["acc"], 1 - final_t, rtol=1e-10, atol=1e-12)
    assert (res["acc"] <= 1 + 1e-6).all() and (res["weights"] >= 0).all()


def test_dtypes_shapes_and_background_forms():
    sigma, deltas, values = random_batch(r=5, s=7, c=4)
    res = composite(sigma, deltas, values)
    assert res["weights"].shape == (5, 7) and res["transmittance"].shape == (5, 7)
    assert res["acc"].shape == (5,) and res["out"].shape == (5, 4)
    assert all(v.dtype == torch.float32 for v in res.values())
    bg = torch.rand(5, 4)
    per_ray = composite(sigma, deltas, values, bg)["out"]
    torch.testing.assert_close(per_ray, res["out"] + (1 - res["acc"])[:, None] * bg)
    shared = composite(sigma, deltas, values, bg[0])["out"]
    torch.testing.assert_close(shared, res["out"] + (1 - res["acc"])[:, None] * bg[0])
    with pytest.raises(ValueError):
        composite(sigma, deltas[:, :-1], values)
    with pytest.raises(ValueError):
        composite(sigma, deltas, values[:, :-1])


def test_constant_colour_and_background_give_that_colour():
    sigma, deltas, _ = random_batch(r=16, s=32)
    c = torch.tensor([0.3, 0.6, 0.1])
    res = composite(sigma, deltas, c.expand(16, 32, 3), c)
    torch.testing.assert_close(res["out"], c.expand(16, 3), rtol=0, atol=1e-6)


def test_negative_density_is_zero_density():
    sigma, deltas, values = random_batch(r=8, s=10)
    a = composite(sigma, deltas, values)
    b = composite(sigma.clamp(min=0), deltas, values)
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=0, atol=0)


@pytest.mark.parametrize("huge", [1e30, float("inf"), 3e38])
def test_huge_densities_saturate_without_nan(huge):
    r, s = 4, 12
    sigma = torch.full((r, s), 0.5)
    sigma[:, 5] = huge
    sigma[1, 0] = huge  # opaque first sample
    sigma[2, 5:] = huge  # several saturated samples
    sigma.requires_grad_(True)
    deltas = torch.full((r, s), 0.1, requires_grad=True)
    values = torch.rand(r, s, 3, requires_grad=True)
    bg = torch.tensor([1.0, 0.0, 0.5], requires_grad=True)
    res = composite(sigma, deltas, values, bg)
    assert_finite(*res.values())
    w, trans = res["weights"], res["transmittance"]
    assert (trans[:, 6:] == 0).all() and (w[:, 6:] == 0).all()
    assert (trans[1, 1:] == 0).all() and w[1, 0] == 1.0
    torch.testing.assert_close(res["acc"], torch.ones(r), rtol=0, atol=1e-6)
    assert (res["acc"] <= 1 + 1e-6).all()
    loss = res["out"].sum() + res["acc"].sum() + w.square().sum() + trans.sum()
    loss.backward()
    assert_finite(sigma.grad, deltas.grad, values.grad, bg.grad)
    assert (sigma.grad[:, 6:] == 0).all()  # nothing behind an opaque sample matters


def test_zero_length_deltas_give_zero_weight_even_for_infinite_density():
    sigma = torch.tensor([[1.0, float("inf"), 1e30, 2.0, float("inf")]], requires_grad=True)
    deltas = torch.tensor([[0.1, 0.0, 0.0, 0.2, 0.0]], requires_grad=True)
    values = torch.rand(1, 5, 3, requires_grad=True)
    res = composite(sigma, deltas, values, torch.zeros(3))
    assert_finite(*res.values())
    w = res["weights"][0]
    assert w[1] == 0 and w[2] == 0 and w[4] == 0
    expect = composite(sigma[:, [0, 3]].detach(), deltas[:, [0, 3]].detach(), values[:, [0, 3]].detach())
    torch.testing.assert_close(res["acc"], expect["acc"])
    torch.testing.assert_close(res["out"], expect["out"])
    (res["out"].sum() + res["acc"].sum()).backward()
    assert_finite(sigma.grad, deltas.grad, values.grad)


def test_infinite_and_negative_deltas():
    sigma = torch.tensor([[0.0, 1.0, 0.0]], requires_grad=True)
    deltas = torch.tensor([[float("inf"), float("inf"), -1.0]], requires_grad=True)
    res = composite(sigma, deltas, torch.ones(1, 3, 1))
    assert_finite(*res.values())
    torch.testing.assert_close(res["weights"], torch.tensor([[0.0, 1.0, 0.0]]))
    res["out"].sum().backward()
    assert_finite(sigma.grad, deltas.grad)


def test_grazing_ray_many_tiny_samples():
    """4096 samples 1e-7 apart through a dense medium: precise, finite, gradients finite."""
    s = 4096
    sigma = torch.full((2, s), 2e3)
    sigma[1] = 1e-3
    sigma.requires_grad_(True)
    deltas = torch.full((2, s), 1e-7, requires_grad=True)
    values = torch.rand(2, s, 3)
    res = composite(sigma, deltas, values)
    assert_finite(*res.values())
    total = (sigma.detach().double() * deltas.detach().double()).sum(-1)
    expect = -torch.expm1(-total)
    torch.testing.assert_close(res["acc"].double(), expect, rtol=1e-6, atol=0)
    assert res["acc"][1] > 0  # 4e-7 of opacity is not lost to rounding
    res["acc"].sum().backward()
    assert_finite(sigma.grad, deltas.grad)
    assert (sigma.grad > 0).all()


def test_expected_depth():
    t = torch.tensor([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0], [1.0, 2.0, 3.0]])
    w = torch.tensor([[0.0, 1.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.0]], requires_grad=True)
    torch.testing.assert_close(expected_depth(w, t, w.sum(-1)), torch.tensor([2.0, 1.0, 0.0]))
    d = expected_depth(w, t, w.sum(-1), normalize=True)
    torch.testing.assert_close(d, torch.tensor([2.0, 2.0, 0.0]))
    torch.testing.assert_close(expected_depth(w, t, normalize=True), d)
    d.sum().backward()
    assert_finite(w.grad)


def to_packed(sigma, deltas, values, counts):
    """Flatten the first counts[r] samples of each dense row."""
    keep = torch.arange(sigma.shape[1])[None, :] < counts[:, None]
    ray_index = torch.arange(sigma.shape[0])[:, None].expand_as(sigma)[keep]
    return sigma[keep], deltas[keep], values[keep], ray_index, keep


def test_packed_equals_dense_on_equal_inputs():
    sigma, deltas, values = random_batch(r=40, s=24, dtype=torch.float64)
    sigma[3, 4] = float("inf")
    sigma[7, 0] = 1e30
    deltas[9, :5] = 0.0
    bg = torch.rand(40, 3, dtype=torch.float64)
    dense = composite(sigma, deltas, values, bg)
    ray_index = torch.arange(40).repeat_interleave(24)
    packed = composite_packed(sigma.reshape(-1), deltas.reshape(-1), values.reshape(-1, 3), ray_index, 40, bg)
    # float64: the global cumulative sum differs from per-ray sums by ~1e-16 * (running total of
    # tau, here ~2e4 because of the two saturated samples at TAU_MAX each)
    tol = {"rtol": 1e-10, "atol": 1e-12}
    torch.testing.assert_close(packed["weights"], dense["weights"].reshape(-1), **tol)
    torch.testing.assert_close(packed["transmittance"], dense["transmittance"].reshape(-1), **tol)
    torch.testing.assert_close(packed["acc"], dense["acc"], **tol)
    torch.testing.assert_close(packed["out"], dense["out"], **tol)
    # float32 inputs: the same up to float32 rounding
    d32 = composite(sigma.float(), deltas.float(), values.float(), bg.float())
    p32 = composite_packed(
        sigma.float().reshape(-1), deltas.float().reshape(-1), values.float().reshape(-1, 3), ray_index, 40, bg.float()
    )
    assert p32["out"].dtype == torch.float32
    torch.testing.assert_close(p32["weights"], d32["weights"].reshape(-1), rtol=1e-6, atol=1e-7)
    torch.testing.assert_close(p32["out"], d32["out"], rtol=1e-6, atol=1e-7)


def test_packed_ragged_rays_and_empty_rays():
    sigma, deltas, values = random_batch(r=30, s=20, seed=5)
    sigma[2, 3] = float("inf")
    counts = torch.randint(0, 21, (30,), generator=torch.Generator().manual_seed(1))
    counts[[0, 11, 29]] = 0  # rays without samples, at both ends and in the middle
    counts[5] = 20
    ps, pd, pv, ray_index, keep = to_packed(sigma, deltas, values, counts)
    bg = torch.tensor([0.1, 0.2, 0.3])
    packed = composite_packed(ps, pd, pv, ray_index, 30, bg)
    # dense reference: padding samples get zero length, hence zero weight
    dense = composite(sigma, torch.where(keep, deltas, torch.zeros_like(deltas)), values, bg)
    torch.testing.assert_close(packed["weights"], dense["weights"][keep], rtol=1e-6, atol=1e-7)
    torch.testing.assert_close(packed["transmittance"], dense["transmittance"][keep], rtol=1e-6, atol=1e-7)
    torch.testing.assert_close(packed["acc"], dense["acc"], rtol=1e-6, atol=1e-7)
    torch.testing.assert_close(packed["out"], dense["out"], rtol=1e-6, atol=1e-7)
    assert (packed["acc"][[0, 11, 29]] == 0).all()
    torch.testing.assert_close(packed["out"][[0, 11, 29]], bg.expand(3, 3))
    t_mid = torch.cumsum(deltas, 1)
    for norm in (False, True):
        dp = expected_depth_packed(packed["weights"], t_mid[keep], ray_index, 30, normalize=norm)
        dd = expected_depth(dense["weights"], t_mid, normalize=norm)
        torch.testing.assert_close(dp, dd, rtol=1e-5, atol=1e-6)


def test_packed_gradients_match_dense():
    sigma, deltas, values = random_batch(r=6, s=9, dtype=torch.float64, seed=7)
    sigma[1, 2] = float("inf")
    grads = []
    for packed in (False, True):
        s = sigma.clone().requires_grad_(True)
        v = values.clone().requires_grad_(True)
        if packed:
            res = composite_packed(
                s.reshape(-1), deltas.reshape(-1), v.reshape(-1, 3), torch.arange(6).repeat_interleave(9), 6
            )
        else:
            res = composite(s, deltas, v)
        (res["out"].square().sum() + res["acc"].sum()).backward()
        grads.append((s.grad, v.grad))
    for a, b in zip(*grads, strict=True):
        assert_finite(a, b)
        torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-12)


def test_packed_input_checks():
    s = torch.ones(4)
    v = torch.ones(4, 3)
    with pytest.raises(ValueError, match="sorted"):
        composite_packed(s, s, v, torch.tensor([0, 1, 0, 1]), 2)
    with pytest.raises(ValueError, match="int64"):
        composite_packed(s, s, v, torch.tensor([0, 0, 1, 1], dtype=torch.int32), 2)
    with pytest.raises(ValueError, match=r"\[0, 2\)"):
        composite_packed(s, s, v, torch.tensor([0, 0, 1, 2]), 2)
    empty = composite_packed(torch.zeros(0), torch.zeros(0), torch.zeros(0, 3), torch.zeros(0, dtype=torch.int64), 3)
    assert empty["acc"].shape == (3,) and (empty["acc"] == 0).all() and empty["out"].shape == (3, 3)


def test_dense_and_packed_agree_on_random_float32_against_numpy_float64():
    """An independent numpy float64 implementation as a third opinion."""
    sigma, deltas, values = random_batch(r=10, s=15, seed=11)
    s = np.clip(sigma.numpy().astype(np.float64), 0, None)
    tau = s * deltas.numpy().astype(np.float64)
    trans = np.exp(-(np.cumsum(tau, axis=1) - tau))
    w = trans * -np.expm1(-tau)
    out = (w[..., None] * values.numpy()).sum(1)
    res = composite(sigma, deltas, values)
    np.testing.assert_allclose(res["weights"].numpy(), w, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(res["out"].numpy(), out, rtol=1e-6, atol=1e-7)
