"""Tests of semstruct.nn.devices."""

import torch

from semstruct.nn.devices import module_device


def test_module_device_is_the_first_parameters_and_a_default_without_any():
    assert module_device(torch.nn.Linear(2, 2)) == torch.device("cpu")
    assert module_device(torch.nn.Linear(2, 2).to("meta")) == torch.device("meta")
    assert module_device(torch.nn.ReLU(), "meta") == torch.device("meta")  # a module without parameters
    assert module_device(lambda x: x) == torch.device("cpu")  # any callable field
