"""The torch networks behind :class:`esn.lstm.LSTMRegressor`.

An :class:`LSTMStack` is stacked LSTM layers and a dense output, initialised and
parametrised like Keras (the source study's framework): Glorot-uniform input kernels,
orthogonal recurrent kernels, zero biases with the forget gate at 1, and ONE bias vector per
gate — torch's second bias ``bias_hh`` is held at zero and frozen, so the trainable count is
Keras's ``4 H (F + H + 1)`` per layer instead of torch's ``4 H (F + H) + 8 H``. The two
parametrisations describe the same functions (only the sum of the biases enters a gate).

:class:`GroupedNetworks` holds one independent stack per group of output columns (one per
axis in the study) and evaluates them together; with a loss that is a sum over groups, each
stack receives exactly the gradient it would get if trained alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

import torch
from torch import nn

__all__ = ["GroupedNetworks", "LSTMStack", "first_step", "n_trainable"]

_FORGET_GATE = 1  # torch gate order: input, forget, cell, output (Keras: i, f, c, o)


class LSTMStack(nn.Module):
    """Stacked LSTM layers followed by a dense layer on every time step.

    Parameters
    ----------
    n_features : int
        Input features per time step.
    hidden_sizes : sequence of int
        Units per LSTM layer, first to last.
    n_out : int
        Outputs per time step.
    generator : torch.Generator
        Source of the initial weights.
    """

    def __init__(
        self,
        n_features: int,
        hidden_sizes: Sequence[int],
        n_out: int,
        generator: torch.Generator,
    ) -> None:
        super().__init__()
        sizes = [n_features, *hidden_sizes]
        self.layers = nn.ModuleList(
            nn.LSTM(n_in, n_h, batch_first=True) for n_in, n_h in pairwise(sizes)
        )
        self.dense = nn.Linear(sizes[-1], n_out)
        with torch.no_grad():
            for layer in self.layers:
                nn.init.xavier_uniform_(layer.weight_ih_l0, generator=generator)
                n_h = layer.hidden_size
                recurrent = torch.empty(n_h, 4 * n_h)
                nn.init.orthogonal_(recurrent, generator=generator)
                layer.weight_hh_l0.copy_(recurrent.T)
                layer.bias_ih_l0.zero_()
                layer.bias_ih_l0[_FORGET_GATE * n_h : (_FORGET_GATE + 1) * n_h] = 1.0
                layer.bias_hh_l0.zero_()
                layer.bias_hh_l0.requires_grad_(False)
            nn.init.xavier_uniform_(self.dense.weight, generator=generator)
            self.dense.bias.zero_()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, T, n_features) -> (B, T, n_out); every sequence starts from zero states."""
        for layer in self.layers:
            x = first_step(layer, x) if x.shape[1] == 1 else layer(x)[0]
        return self.dense(x)


def first_step(layer: nn.LSTM, x: torch.Tensor) -> torch.Tensor:
    """Output of ``layer`` on (B, 1, F) inputs from zero states, without the recurrent product.

    With ``h0 = c0 = 0`` the recurrent kernel multiplies zeros and the forget gate multiplies
    ``c0``, so ``h = sigmoid(o) * tanh(sigmoid(i) * tanh(g))`` with the gates from the input
    kernel alone: the same numbers as ``layer(x)[0]`` (and no gradient for ``weight_hh``, which
    it would receive as zeros), at a fraction of the cost.
    """
    gates = nn.functional.linear(x, layer.weight_ih_l0, layer.bias_ih_l0 + layer.bias_hh_l0)
    i, _, g, o = gates.chunk(4, dim=-1)
    return torch.sigmoid(o) * torch.tanh(torch.sigmoid(i) * torch.tanh(g))


class GroupedNetworks(nn.Module):
    """Independent :class:`LSTMStack` s, one per group of output columns.

    Parameters
    ----------
    stacks : sequence of LSTMStack
        One network per group, in output-column order.
    """

    def __init__(self, stacks: Sequence[LSTMStack]) -> None:
        super().__init__()
        self.stacks = nn.ModuleList(stacks)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, T, G, F) group inputs -> (B, T, n_out) outputs of all groups side by side."""
        return torch.cat([net(x[:, :, g]) for g, net in enumerate(self.stacks)], dim=-1)


def n_trainable(module: nn.Module) -> int:
    """Number of trainable weights (parameters with ``requires_grad``)."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)
