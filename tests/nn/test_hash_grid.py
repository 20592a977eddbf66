"""Tests of semstruct.nn.hash_grid (multi-resolution hash encoding and one-blob, §3.3.1)."""

import pytest
import torch

from semstruct.nn.hash_grid import HashGrid, level_resolutions, one_blob

BOUNDS = [[-1.0, -2.0, 0.0], [1.0, 2.0, 1.0]]


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_level_resolutions_geometric():
    res = level_resolutions(16, 16, 512)
    assert res[0] == 16 and res[-1] == 512
    assert all(b > a for a, b in zip(res, res[1:]))


def test_output_shape_and_levels():
    g = HashGrid(BOUNDS, levels=8, features=2, log2_table=12, base_resolution=4, finest_resolution=64)
    x = torch.rand(100, 3) * torch.tensor([2.0, 4.0, 1.0]) + torch.tensor([-1.0, -2.0, 0.0])
    f = g(x)
    assert f.shape == (100, 16) and g.out_dim == 16
    # coarse levels are dense (fit in the table), fine ones hashed
    assert bool(g.dense[0]) and not bool(g.dense[-1])
    assert g.embeddings.shape[0] == int(g.offsets[-1])


def test_dense_level_interpolates_linear_function_exactly():
    """Trilinear interpolation reproduces a function that is linear in the vertex coordinates."""
    g = HashGrid([[0, 0, 0], [1, 1, 1]], levels=1, features=1, log2_table=12, base_resolution=8, finest_resolution=8)
    r = int(g.resolutions[0])
    ijk = torch.stack(torch.meshgrid(*[torch.arange(r + 1)] * 3, indexing="ij"), -1).reshape(-1, 3)
    a = torch.tensor([0.3, -1.2, 2.0])
    with torch.no_grad():
        rows = g._indices(ijk[:, None, None, :])[:, 0, 0]
        g.embeddings[rows, 0] = (ijk.float() * a).sum(-1) + 0.5
    u = torch.rand(200, 3)
    expected = (u * r * a).sum(-1) + 0.5
    torch.testing.assert_close(g(u)[:, 0], expected, atol=1e-4, rtol=1e-4)
    # the boundary u = 1 is inside the grid
    torch.testing.assert_close(g(torch.ones(1, 3))[:, 0], (r * a).sum(-1, keepdim=True) + 0.5, atol=1e-4, rtol=1e-4)


def test_continuity():
    g = HashGrid(BOUNDS, levels=8, log2_table=12, base_resolution=4, finest_resolution=128, init_scale=1.0)
    x = torch.rand(500, 3) * torch.tensor([2.0, 4.0, 1.0]) + torch.tensor([-1.0, -2.0, 0.0])
    near = (g(x + 1e-5 * torch.randn_like(x)) - g(x)).norm(dim=-1)
    far = (g(x.roll(1, 0)) - g(x)).norm(dim=-1)
    assert near.max() < 1e-2
    assert far.median() > 0.5


def test_gradients_reach_table():
    g = HashGrid(BOUNDS, levels=4, log2_table=10, base_resolution=4, finest_resolution=32)
    x = torch.rand(64, 3) * 0.5
    g(x).pow(2).sum().backward()
    assert g.embeddings.grad is not None
    touched = (g.embeddings.grad.abs().sum(-1) > 0).sum()
    assert 0 < touched < g.embeddings.shape[0]


def test_one_blob():
    x = torch.tensor([[0.03, 0.52, 0.97]])
    e = one_blob(x, bins=16)
    assert e.shape == (1, 48)
    per_dim = e.reshape(3, 16)
    assert per_dim.argmax(-1).tolist() == [0, 8, 15]
    assert bool((per_dim.sum(-1) <= 1.0 + 1e-6).all()) and bool((per_dim.sum(-1) > 0.6).all())
    # smooth in x
    assert (one_blob(x + 1e-4, 16) - e).abs().max() < 1e-2


def test_fast_path_matches_reference():
    g = HashGrid(BOUNDS, levels=8, log2_table=10, base_resolution=4, finest_resolution=128, init_scale=1.0)
    assert 0 < int(g.dense.sum()) < 8  # both dense and hashed levels
    u = torch.rand(300, 3)
    u[:5] = torch.tensor([0.0, 1.0, 0.5])
    torch.testing.assert_close(g.encode_normalized(u), g._encode_reference(u))


@pytest.mark.parametrize("threads", [1, 2])
def test_fast_path_table_gradient_matches_reference(threads):
    """The hand-written backward of the fast path gives the reference's table gradient, at 1 and 2 intra-op threads."""
    torch.set_num_threads(threads)
    g = HashGrid(BOUNDS, levels=8, log2_table=10, base_resolution=4, finest_resolution=128, init_scale=1.0)
    u = torch.rand(300, 3)
    u[:5] = torch.tensor([0.0, 1.0, 0.5])
    up = torch.randn(300, g.out_dim)
    (g.encode_normalized(u) * up).sum().backward()
    fast = g.embeddings.grad.clone()
    g.embeddings.grad = None
    (g._encode_reference(u) * up).sum().backward()
    torch.testing.assert_close(fast, g.embeddings.grad)


def test_point_gradient_path_matches_reference():
    """With ``u`` requiring grad the differentiable path is used; values and point gradients match the reference."""
    g = HashGrid(BOUNDS, levels=8, log2_table=10, base_resolution=4, finest_resolution=128, init_scale=1.0)
    u = torch.rand(200, 3).requires_grad_()
    a = g.encode_normalized(u)
    (ga,) = torch.autograd.grad(a.pow(2).sum(), u)
    b = g._encode_reference(u)
    (gb,) = torch.autograd.grad(b.pow(2).sum(), u)
    torch.testing.assert_close(a, b)
    torch.testing.assert_close(ga, gb, rtol=1e-4, atol=1e-4)  # float32 sums in another order


def test_point_gradients_of_the_fast_path_match_the_differentiable_reference():
    torch.manual_seed(0)
    grid = HashGrid([[0, 0, 0], [1, 1, 1]], levels=8, log2_table=10, base_resolution=4, finest_resolution=64, init_scale=0.5)
    u = torch.rand(500, 3, requires_grad=True)
    weights = torch.randn(500, grid.out_dim)
    (grid.encode_normalized(u) * weights).sum().backward()
    fast_u, fast_table = u.grad.clone(), grid.embeddings.grad.clone()
    u.grad = grid.embeddings.grad = None
    (grid._encode_differentiable(u) * weights).sum().backward()
    torch.testing.assert_close(fast_u, u.grad, rtol=1e-5, atol=1e-4)
    torch.testing.assert_close(fast_table, grid.embeddings.grad, rtol=1e-5, atol=1e-5)
    assert fast_u.abs().max() > 1.0  # the comparison is not between two zero gradients
