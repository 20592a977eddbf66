"""Tests of semstruct.nn.volume_conv: the split batch-of-one convolution equals nn.Conv3d."""

import pytest
import torch

from semstruct.nn.volume_conv import VolumeConv3d


def _pair(c_in, c_out, k, bias):
    torch.manual_seed(0)
    plain = torch.nn.Conv3d(c_in, c_out, k, padding=k // 2, bias=bias).double()
    fast = VolumeConv3d(c_in, c_out, k, bias=bias).double()
    fast.load_state_dict(plain.state_dict())
    return plain, fast


@pytest.mark.parametrize("dims", [(7, 5, 4), (8, 3, 6), (2, 4, 4), (3, 3, 3)])
@pytest.mark.parametrize("k,bias", [(3, False), (5, True), (1, True)])
def test_output_and_gradients_equal_conv3d(dims, k, bias):
    plain, fast = _pair(3, 4, k, bias)
    x = torch.randn(1, 3, *dims, dtype=torch.float64, requires_grad=True)
    x2 = x.detach().clone().requires_grad_()
    y, y2 = plain(x), fast(x2)
    assert y2.shape == y.shape == (1, 4, *dims)
    torch.testing.assert_close(y2, y, rtol=0, atol=1e-12)
    g = torch.randn_like(y)
    y.backward(g)
    y2.backward(g)
    torch.testing.assert_close(x2.grad, x.grad, rtol=0, atol=1e-12)
    torch.testing.assert_close(fast.weight.grad, plain.weight.grad, rtol=0, atol=1e-10)


def test_batches_and_thin_volumes_use_the_plain_convolution(monkeypatch):
    plain, fast = _pair(2, 3, 3, True)
    plain_calls = []
    conv3d_forward = torch.nn.Conv3d.forward
    monkeypatch.setattr(torch.nn.Conv3d, "forward", lambda self, x: plain_calls.append(self) or conv3d_forward(self, x))
    for x in (torch.randn(3, 2, 5, 4, 4, dtype=torch.float64), torch.randn(1, 2, 1, 4, 4, dtype=torch.float64)):
        torch.testing.assert_close(fast(x), plain(x), rtol=0, atol=1e-12)
    assert plain_calls.count(fast) == 2
    fast(torch.randn(1, 2, 5, 4, 4, dtype=torch.float64))  # a single volume of several planes is split instead
    assert plain_calls.count(fast) == 2


def test_state_dict_is_that_of_conv3d():
    plain, fast = _pair(2, 3, 3, True)
    assert fast.state_dict().keys() == plain.state_dict().keys()
    assert fast.padding == (1, 1, 1)


def test_even_kernel_is_refused():
    with pytest.raises(ValueError, match="odd kernel_size, got 4"):
        VolumeConv3d(2, 3, 4)
