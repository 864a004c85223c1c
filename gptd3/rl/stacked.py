"""The networks of S seeds' TD3 learners as stacked weights, with hand-written forward and backward passes.

Every network of the seed-batched learner (:mod:`gptd3.rl.batched`) is a ReLU MLP held as one
``(S * P, fan_in, fan_out)`` weight and one ``(S * P, 1, fan_out)`` bias per layer: ``S`` seeds times
``P`` parallel networks per seed (the two critics of TD3, the x and y paths of the TD3_1 actor, or one
MLP actor). Each layer of all of them is then one batched matrix product (``torch.baddbmm``), and
back-propagation is at most three per layer, so the fixed cost of a torch call is paid once for every
seed. The rows of seed ``s`` are ``s * P .. s * P + P - 1``; no operation mixes rows, and with the
pinned kernels (:mod:`gptd3.core.numerics`) a seed's rows come out the same whatever ``S`` is
(``tests/test_batched.py`` checks it).

:class:`Stack` converts between a stable-baselines3 module of each seed (an actor's ``mu``, a
``DualPathMLP``, or a ``ContinuousCritic``) and the stacked tensors, so that the learner starts from the
weights SB3 initialises for the seed and saves every seed as an SB3 model that ``TD3.load`` reads.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from gptd3.rl.policies import DualPathMLP


def _entries(module: nn.Module) -> tuple[list[tuple], int, bool, torch.Tensor | None]:
    """``(parameter, layer, "w" | "b", path)`` of every parameter of an SB3 network, the number of parallel
    networks P, whether the output is tanh, and the input route (``DualPathMLP``'s; None for the others).
    ``path`` None: the parameter holds all P paths stacked already (``DualPathMLP``)."""
    if isinstance(module, DualPathMLP):
        _check_relu([module.activation])
        entries = [(w, i, "w", None) for i, w in enumerate(module.weights)]
        entries += [(b, i, "b", None) for i, b in enumerate(module.biases)]
        return entries, 2, True, module.order
    if isinstance(module, nn.Sequential):
        return _sequential(module, 0), 1, isinstance(module[-1], nn.Tanh), None
    q_nets = getattr(module, "q_networks", None)
    if q_nets is not None:
        entries = [e for c, q in enumerate(q_nets) for e in _sequential(q, c)]
        return entries, len(q_nets), False, None
    raise TypeError(f"the batched learner cannot stack a {type(module).__name__}")


def _sequential(seq: nn.Sequential, path: int) -> list[tuple]:
    linear = [m for m in seq if isinstance(m, nn.Linear)]
    others = [m for m in seq if not isinstance(m, nn.Linear)]
    _check_relu(others[:-1] if others and isinstance(others[-1], nn.Tanh) else others)
    return [e for i, m in enumerate(linear) for e in ((m.weight, i, "w", path), (m.bias, i, "b", path))]


def _check_relu(activations: Sequence[nn.Module]) -> None:
    if not all(isinstance(a, nn.ReLU) for a in activations):
        raise TypeError(f"the batched learner supports ReLU hidden layers, got {list(activations)}")


ALIGN = 16
"""Floats each layer's block and each seed's block are padded to: a multiple of the widest vector (AVX-512's 16
floats), so that an element-wise kernel over a whole stack (Adam, the Polyak average) runs no scalar tail and
every element of a seed takes the same vector lane whatever ``S`` is."""


def _padded(n: int) -> int:
    return -(-n // ALIGN) * ALIGN


class Stack:
    """One network of every seed as stacked weights (module docstring).

    The parameters live in one ``(S, L)`` tensor, :attr:`flat` (what the optimiser steps and the targets
    average), one row per seed with every layer's ``(P, in, out)`` weight and ``(P, 1, out)`` bias at fixed,
    aligned offsets (:data:`ALIGN`); :meth:`layers` gives them as ``(S * P, in, out)`` copies for the batched
    products, and :meth:`set_grads` writes gradients back into ``flat.grad``.

    Args:
        modules: The seed's SB3 network, one per seed, all of the same architecture; the stack starts
            from their weights.
        device: Where the stacked weights (and so every product of the learner) live.
    """

    def __init__(self, modules: Sequence[nn.Module], device: torch.device | str = "cpu") -> None:
        self.S = len(modules)
        entries, self.P, self.tanh, self.route = _entries(modules[0])
        self.route = None if self.route is None else self.route.to(device)
        self.entries = entries
        shapes: dict[tuple[int, str], tuple[int, ...]] = {}
        for param, layer, kind, path in entries:
            shapes[layer, kind] = _stacked_shape(param, kind, path, self.P)
        self.n_layers = 1 + max(layer for layer, _ in shapes)
        self.slots: dict[tuple[int, str], tuple[int, tuple[int, ...]]] = {}
        offset = 0
        for layer in range(self.n_layers):
            for kind in ("w", "b"):
                shape = shapes[layer, kind]
                self.slots[layer, kind] = (offset, shape)
                offset += _padded(int(torch.Size(shape).numel()))
        self.flat = torch.zeros(self.S, offset, requires_grad=True, device=device)
        self.flat.grad = torch.zeros(self.S, offset, device=device)
        self._cache: dict[bool, list] = {}
        for s, module in enumerate(modules):
            self.load(s, module)

    def view(self, t: torch.Tensor, layer: int, kind: str) -> torch.Tensor:
        """The ``(S, P, in, out)`` (or ``(S, P, 1, out)``) view of one layer's slot in ``t`` (``flat``, its
        gradient or an Adam moment, all of ``flat``'s layout)."""
        offset, shape = self.slots[layer, kind]
        n = int(torch.Size(shape).numel())
        return t[:, offset : offset + n].view(self.S, *shape)

    def changed(self) -> None:
        """Forget the copies :meth:`layers` made (call after every change of :attr:`flat`)."""
        self._cache.clear()

    def layers(self, first: bool = False) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """``(weight, bias)`` per layer as fresh ``(S * P, in, out)`` and ``(S * P, 1, out)`` tensors; ``first``:
        only the first of each seed's P networks, ``(S, in, out)`` (TD3's actor loss reads the first critic).
        Copies, made once per change of the weights: always fresh, aligned memory, whatever ``S`` is."""
        if first not in self._cache:
            flat = self.flat.detach()
            out = []
            for layer in range(self.n_layers):
                pair = []
                for kind in ("w", "b"):
                    v = self.view(flat, layer, kind)
                    v = v[:, 0] if first else v.reshape(self.S * self.P, *v.shape[2:])
                    pair.append(v.clone(memory_format=torch.contiguous_format))
                out.append(tuple(pair))
            self._cache[first] = out
        return self._cache[first]

    def set_grads(self, grads: list[tuple[torch.Tensor, torch.Tensor]]) -> None:
        """Write per-layer ``(S * P, ...)`` weight and bias gradients into ``flat.grad``."""
        g = self.flat.grad
        for layer, pair in enumerate(grads):
            for kind, value in zip(("w", "b"), pair, strict=True):
                v = self.view(g, layer, kind)
                v.copy_(value.reshape(v.shape))

    def _part(self, t: torch.Tensor, s: int, layer: int, kind: str, path: int | None) -> torch.Tensor:
        part = self.view(t, layer, kind)[s]
        return part if path is None else part[path]

    def to_module_layout(self, s: int, layer: int, kind: str, path: int | None, t: torch.Tensor) -> torch.Tensor:
        """Seed ``s``'s part of a tensor of ``flat``'s layout (the weights or an Adam moment) in the SB3
        parameter's layout."""
        part = self._part(t, s, layer, kind, path)
        if path is None:
            return part.clone()
        return part.T.clone() if kind == "w" else part.reshape(-1).clone()

    def _pairs(self, module: nn.Module) -> list[tuple]:
        """This stack's entries with the matching parameter of ``module`` (another seed's network) appended."""
        return [(*e, m[0]) for e, m in zip(self.entries, _entries(module)[0], strict=True)]

    def put(self, t: torch.Tensor, s: int, layer: int, kind: str, path: int | None, value: torch.Tensor) -> None:
        """Write an SB3 parameter's value (or Adam moment) of seed ``s`` into ``t``, a tensor of ``flat``'s layout."""
        part = self._part(t, s, layer, kind, path)
        value = value.detach()
        part.copy_(value if path is None else (value.T if kind == "w" else value.reshape(part.shape)))

    def load(self, s: int, module: nn.Module) -> None:
        """Set seed ``s``'s weights from its SB3 network."""
        with torch.no_grad():
            for _, layer, kind, path, param in self._pairs(module):
                self.put(self.flat, s, layer, kind, path, param)
        self.changed()

    def store(self, s: int, module: nn.Module, moments: dict | None = None, optimizer=None) -> None:
        """Copy seed ``s``'s weights into its SB3 network, and with ``moments`` (this stack's Adam state, of
        ``flat``'s layout) the Adam moments into the SB3 ``optimizer`` that holds the network's parameters."""
        with torch.no_grad():
            for _, layer, kind, path, param in self._pairs(module):
                param.copy_(self.to_module_layout(s, layer, kind, path, self.flat))
                if moments:  # SB3's optimiser lives beside its (CPU) parameters
                    optimizer.state[param] = {
                        "step": moments["step"].cpu().clone(),
                        "exp_avg": self.to_module_layout(s, layer, kind, path, moments["exp_avg"]).cpu(),
                        "exp_avg_sq": self.to_module_layout(s, layer, kind, path, moments["exp_avg_sq"]).cpu(),
                    }

    # ------------------------------------------------------------------ computation
    def inputs(self, x: torch.Tensor) -> torch.Tensor:
        """``(S, B, d)`` per-seed inputs -> ``(S * P, B, d')`` network inputs (routed or repeated over P)."""
        S, B, d = x.shape
        if self.route is not None:
            k = d // self.P
            return x.index_select(2, self.route).view(S, B, self.P, k).transpose(1, 2).reshape(S * self.P, B, k)
        if self.P == 1:
            return x
        return x.unsqueeze(1).expand(S, self.P, B, d).reshape(S * self.P, B, d)

    def outputs(self, y: torch.Tensor) -> torch.Tensor:
        """``(S * P, B, out)`` -> the seeds' outputs: ``(S, B, P)`` for a routed actor (one output per path),
        ``(S, B, out)`` for an MLP actor, ``(S, P, B, out)`` for the critics (P of them per seed)."""
        n, B, out = y.shape
        S = n // self.P
        if self.route is not None:
            return y.view(S, self.P, B).transpose(1, 2)
        return y if self.tanh else y.view(S, self.P, B, out)  # an MLP actor's (S, B, out); critics' (S, P, B, out)

    def output_grad(self, g: torch.Tensor) -> torch.Tensor:
        """The gradient at :meth:`outputs`'s result back in the ``(S * P, B, out)`` layout."""
        if self.route is not None:
            S, B, P = g.shape
            return g.transpose(1, 2).reshape(S * P, B, 1)
        return g.reshape(-1, *g.shape[-2:])


def _stacked_shape(param: torch.Tensor, kind: str, path: int | None, P: int) -> tuple[int, ...]:
    if path is None:
        return tuple(param.shape)
    return (P, *param.shape[::-1]) if kind == "w" else (P, 1, param.shape[0])


def forward(layers: list, h: torch.Tensor, tanh: bool, keep: list | None = None) -> torch.Tensor:
    """A stacked ReLU MLP on ``(N, B, in)`` inputs; ``keep`` collects every layer's input for :func:`backward`."""
    last = len(layers) - 1
    for i, (w, b) in enumerate(layers):
        if keep is not None:
            keep.append(h)
        if w.shape[-1] == 1:  # a one-output layer as a weighted sum (three times cheaper than a batched product)
            h = tree_sum(h * w.transpose(1, 2), -1).add_(b)
        else:
            h = torch.baddbmm(b, h, w)
        if i < last:
            h = h.relu_()
    return h.tanh_() if tanh else h


def backward(
    layers: list, kept: list, y: torch.Tensor, gy: torch.Tensor, tanh: bool, grads: list | None, inputs: bool = False
) -> torch.Tensor | None:
    """Back-propagate ``gy`` (the loss gradient at output ``y``) through the layers :func:`forward` kept.

    With ``grads`` (a list) the per-layer ``(weight, bias)`` gradients are put into it (for
    :meth:`Stack.set_grads`); with ``inputs`` the gradient at the input is returned.
    """
    g = gy * (1 - y * y) if tanh else gy
    for i in range(len(layers) - 1, -1, -1):
        w, _ = layers[i]
        h = kept[i]
        single = w.shape[-1] == 1
        if grads is not None:
            # sums over the batch: torch's sum where it runs along vectors of outputs (its order then depends on
            # the batch alone), halving (tree_sum) for the single outputs, where torch's order depends on S
            gw = (h * g).sum(1, keepdim=True).transpose(1, 2) if single else torch.bmm(h.transpose(1, 2), g)
            grads.insert(0, (gw, tree_sum(g, 1) if single else g.sum(1, keepdim=True)))
        if i == 0 and not inputs:
            return None
        g = g * w.transpose(1, 2) if single else torch.bmm(g, w.transpose(1, 2))
        if i > 0:
            g = torch.ops.aten.threshold_backward(g, h, 0)  # ReLU's gradient: zero where its output was
    return g


def tree_sum(x: torch.Tensor, dim: int) -> torch.Tensor:
    """The sum over ``dim`` (kept, of size 1) by halving: element-wise additions in a fixed order.

    torch's own ``sum`` picks its summation order by the shape of the whole tensor (over how many outputs it
    vectorises), so a seed's sum could change with ``S``; additions of halves give every row the same order.
    """
    n = x.shape[dim]
    size = 1 << max(n - 1, 0).bit_length()
    if size != n:
        pad = list(x.shape)
        pad[dim] = size - n
        x = torch.cat([x, x.new_zeros(pad)], dim)
    while x.shape[dim] > 1:
        half = x.shape[dim] // 2
        x = x.narrow(dim, 0, half) + x.narrow(dim, half, half)
    return x
