"""Forward and backward passes of the policies' ReLU MLPs, written out as matrix products.

At batch 64 with 256-unit layers, autograd's graph recording and engine cost about a fifth of
a TD3 update on a CPU, as much as several of its matrix products. The networks stay
``nn.Module``s (checkpoints, optimizers and :class:`~sarl_cli.policy.agents.SoftUpdate` see
the same parameters); this module only reads
their weights and writes gradients into their ``.grad`` buffers in place, which a fused Adam
step then consumes. A test checks every gradient against autograd's.
"""

from __future__ import annotations

import torch
from torch import nn

from sarl_cli.policy.agents.networks import EnsembleLinear


class _Layer:
    """Detached views of a layer's live parameters (so no op here records autograd history,
    and in-place optimizer steps and ``load_state_dict`` show through), and the parameters
    themselves, whose ``.grad`` buffers the weight gradients are written into."""

    def __init__(self, weight: nn.Parameter, bias: nn.Parameter) -> None:
        self.weight_param, self.bias_param = weight, bias
        self.weight, self.bias = weight.detach(), bias.detach()


class _Linear(_Layer):
    """An ``nn.Linear``: weight (out, in)."""

    def __init__(self, layer: nn.Linear) -> None:
        super().__init__(layer.weight, layer.bias)
        self.weight_t = self.weight.t()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.addmm(self.bias, x, self.weight_t)

    def weight_grads(self, x: torch.Tensor, grad: torch.Tensor) -> None:
        torch.mm(grad.t(), x, out=_grad_buffer(self.weight_param))
        torch.sum(grad, 0, out=_grad_buffer(self.bias_param))

    def input_grad(self, grad: torch.Tensor) -> torch.Tensor:
        return torch.mm(grad, self.weight)


class _Ensemble(_Layer):
    """Members of an :class:`EnsembleLinear`: weight (E, in, out), inputs (E, B, in), one
    matrix product per member (on CPUs a batched product of two members was slower than two
    plain ones; a twin critic's members may share one input, expanded).

    ``members`` selects some of them as a view, e.g. ``slice(0, 1)`` for the first critic of
    a seed's twin pair; those are used for input gradients only.
    """

    def __init__(self, layer: EnsembleLinear, members: slice | None = None) -> None:
        super().__init__(layer.weight, layer.bias)
        self.subset = members is not None
        if self.subset:
            self.weight, self.bias = self.weight[members], self.bias[members]
        self.weight_t = self.weight.transpose(1, 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = x.new_empty(len(self.weight), x.shape[1], self.weight.shape[2])
        for k in range(len(self.weight)):
            torch.addmm(self.bias[k], x[k], self.weight[k], out=out[k])
        return out

    def weight_grads(self, x: torch.Tensor, grad: torch.Tensor) -> None:
        if self.subset:
            raise TypeError("a subset of ensemble members has no weight gradients of its own")
        weight_grad = _grad_buffer(self.weight_param)
        for k in range(len(self.weight)):
            torch.mm(x[k].t(), grad[k], out=weight_grad[k])
        torch.sum(grad, 1, keepdim=True, out=_grad_buffer(self.bias_param))

    def input_grad(self, grad: torch.Tensor) -> torch.Tensor:
        return torch.stack([torch.mm(grad[k], self.weight_t[k]) for k in range(len(grad))])


class ExplicitMLP:
    """A Linear-ReLU-...-Linear stack, evaluated and differentiated without autograd.

    Args:
        module: an ``nn.Sequential`` of ``nn.Linear`` or :class:`EnsembleLinear` layers with an
            ``nn.ReLU`` between consecutive ones and a linear output.
        members: evaluate only these members of every ensemble layer (a slice), for input
            gradients; all of them by default.

    :meth:`backward` overwrites each parameter's ``.grad`` buffer in place (allocated on first
    use), so no zeroing between updates is needed.
    """

    def __init__(self, module: nn.Module, members: slice | None = None) -> None:
        self.layers: list = []
        expect_linear = True
        for leaf in module:
            if expect_linear and isinstance(leaf, nn.Linear) and members is None:
                self.layers.append(_Linear(leaf))
            elif expect_linear and isinstance(leaf, EnsembleLinear):
                self.layers.append(_Ensemble(leaf, members))
            elif not expect_linear and isinstance(leaf, nn.ReLU):
                pass
            else:
                raise TypeError(f"ExplicitMLP cannot run {type(leaf).__name__} here")
            expect_linear = not expect_linear
        if expect_linear:
            raise TypeError("ExplicitMLP needs a linear output layer")

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """The output and the input of every layer (what :meth:`backward` needs)."""
        inputs = []
        for i, layer in enumerate(self.layers):
            if i:
                x = x.relu_()
            inputs.append(x)
            x = layer.forward(x)
        return x, inputs

    def backward(
        self,
        inputs: list[torch.Tensor],
        grad: torch.Tensor,
        weight_grads: bool = True,
        input_grad: bool = False,
    ) -> torch.Tensor | None:
        """Backpropagate ``grad`` (dLoss/dOutput) through the stack.

        Writes dLoss/dParameter into every parameter's ``.grad`` when ``weight_grads``, and
        returns dLoss/dInput when ``input_grad``.
        """
        for i in reversed(range(len(self.layers))):
            layer = self.layers[i]
            if weight_grads:
                layer.weight_grads(inputs[i], grad)
            if i == 0 and not input_grad:
                return None
            grad = layer.input_grad(grad)
            if i:  # through the ReLU that produced this layer's input
                grad = _relu_backward(grad, inputs[i])
        return grad


def _relu_backward(grad: torch.Tensor, output: torch.Tensor) -> torch.Tensor:
    """Zero ``grad`` (in place) where the ReLU's ``output`` is 0."""
    return torch.ops.aten.threshold_backward.grad_input(grad, output, 0, grad_input=grad)


def _grad_buffer(param: nn.Parameter) -> torch.Tensor:
    """``param.grad``, allocated if it is missing (first use, or after ``zero_grad``)."""
    if param.grad is None:
        param.grad = torch.empty_like(param)
    return param.grad
