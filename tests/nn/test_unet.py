import pytest
import torch

from semstruct.nn.unet import UNet

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.mark.parametrize("size", [(16, 16), (13, 22), (5, 7)])
def test_output_has_the_input_size(size):
    torch.manual_seed(0)
    net = UNet(3, 2, (4, 8, 16))
    assert net(torch.randn(2, 3, *size)).shape == (2, 2, *size)


def test_guide_reaches_every_level():
    torch.manual_seed(0)
    net = UNet(3, 1, (4, 8, 16), guide_channels=2)
    # Each block's first convolution takes the guide channels beside its input.
    assert [block[0].in_channels for block in net.down] == [3 + 2, 4 + 2, 8 + 2]
    assert [block[0].in_channels for block in net.up] == [16 + 8 + 2, 8 + 4 + 2]
    x = torch.randn(1, 3, 12, 12)
    guide = torch.zeros(1, 2, 12, 12)
    moved = guide.clone()
    moved[:, :, 6, 6] = 1.0
    assert not torch.equal(net(x, guide), net(x, moved))


def test_he_initialisation_without_a_guide():
    torch.manual_seed(0)
    net = UNet(1, 1, (4, 8))
    convs = [m for m in net.modules() if isinstance(m, torch.nn.Conv2d) and m is not net.head]
    assert all((c.bias == 0).all() for c in convs)
    assert net(torch.randn(1, 1, 9, 9)).shape == (1, 1, 9, 9)
