"""Sound bounds of ``spec @ net(x)`` for every x in a box: interval (IBP) and CROWN.

CROWN (Zhang et al., 2018) bounds each activation between two lines over its pre-activation
range and propagates a linear bound backwards to the input box, where a linear function's
extremes are exact. Every intermediate layer's range comes from the same backward pass, so
the final bound is the full CROWN bound; it is then intersected with the interval bound
(both are sound). All arithmetic is float64 and widened by ``SLACK``, so rounding cannot
make a bound unsound for the float32 network the controllers run (its error is far smaller).
"""

from __future__ import annotations

import torch

from rlctl.certify.network import Mlp, activate

SLACK = 1e-5
"""Absolute widening of every output bound: covers float32 evaluation of the real network."""


def _linear_interval(w, b, lo, hi):
    """Exact range of ``x @ w.T + b`` over the box [lo, hi]."""
    centre, radius = (hi + lo) / 2, (hi - lo) / 2
    mid, rad = centre @ w.T + b, radius @ w.abs().T
    return mid - rad, mid + rad


def interval_bounds(net: Mlp, lo: torch.Tensor, hi: torch.Tensor):
    """IBP: propagate the box layer by layer (activations are monotone)."""
    for k, (w, b) in enumerate(zip(net.weights, net.biases, strict=True)):
        lo, hi = _linear_interval(w, b, lo, hi)
        if k < len(net.weights) - 1:
            lo, hi = activate(net.activation, lo), activate(net.activation, hi)
    return lo, hi


def _tanh_critical(k: torch.Tensor) -> list[torch.Tensor]:
    """Where tanh' = 1 - tanh^2 equals the slope k: z = +-atanh(sqrt(1 - k))."""
    root = torch.sqrt((1 - k).clamp(0, 1 - 1e-15))
    return [torch.atanh(root), -torch.atanh(root)]


def _elu_critical(k: torch.Tensor) -> list[torch.Tensor]:
    """Where ELU' = exp(z) (z < 0) equals k: z = log k; and the kink at 0."""
    return [torch.log(k.clamp(1e-300, 1.0)), torch.zeros_like(k)]


def relaxation(name: str, lo: torch.Tensor, hi: torch.Tensor):
    """Lines ``k_l z + b_l <= act(z) <= k_u z + b_u`` on [lo, hi], per neuron.

    ReLU: the triangle relaxation (lower slope 0 or 1, whichever is tighter). Tanh and ELU:
    both lines take the chord's slope k; their offsets are the exact min and max of
    ``act(z) - k z`` on [lo, hi], found among the ends and the points where act' = k.
    """
    if name == "relu":
        unstable = (lo < 0) & (hi > 0)
        k_u = torch.where(unstable, hi / (hi - lo).clamp_min(1e-300), (lo >= 0).double())
        b_u = torch.where(unstable, -k_u * lo, torch.zeros_like(lo))
        k_l = torch.where(unstable, (hi > -lo).double(), (lo >= 0).double())
        return k_l, torch.zeros_like(lo), k_u, b_u
    width = hi - lo
    mid = (hi + lo) / 2
    chord = (activate(name, hi) - activate(name, lo)) / width.clamp_min(1e-300)
    deriv_mid = 1 - torch.tanh(mid) ** 2 if name == "tanh" else torch.where(mid > 0, 1.0, mid.exp())
    k = torch.where(width > 1e-9, chord, deriv_mid)
    critical = _tanh_critical(k) if name == "tanh" else _elu_critical(k)
    points = [lo, hi, *(c.clamp(lo, hi) for c in critical)]
    gaps = torch.stack([activate(name, z) - k * z for z in points])
    pad = 1e-12 * (1 + lo.abs().maximum(hi.abs()))
    return k, gaps.amin(0) - pad, k, gaps.amax(0) + pad


def _mv(a: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """``a @ v`` per box: a ``[m, n]`` (shared) or ``[B, m, n]``, v ``[B, n]`` -> ``[B, m]``."""
    if a.dim() == 2:
        return v @ a.T
    return (a @ v[..., None]).squeeze(-1)


def _through(a: torch.Tensor, k: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """``(a * k) @ w`` per box (k ``[B, h]`` scales a's columns), in the cheaper order."""
    if w.shape[1] >= a.shape[-2]:
        return (a * k[..., None, :]) @ w
    kw = k[..., None] * w  # [B, h, n]
    if a.dim() == 3:
        return a @ kw
    boxes, h, n = kw.shape  # a shared: one GEMM over every box at once
    return (a @ kw.transpose(0, 1).reshape(h, boxes * n)).reshape(-1, boxes, n).transpose(0, 1)


def _backward(net: Mlp, layer: int, spec: torch.Tensor, lo, hi, pre: list):
    """Bounds of ``spec @ z_layer`` (z = pre-activation of ``layer``) over the input box.

    Each activation's relaxation is folded into the product with the linear layer below it
    (``(A+ k) W``, computed as ``A+ (k W)`` when that is smaller), so no ``[boxes, width,
    width]`` tensor is formed for the small networks we train.
    """
    a_lo = spec @ net.weights[layer]
    a_hi = a_lo
    c_lo = (spec @ net.biases[layer]).expand(lo.shape[0], -1)
    c_hi = c_lo
    for j in range(layer - 1, -1, -1):
        k_l, b_l, k_u, b_u = relaxation(net.activation, *pre[j])
        w, b = net.weights[j], net.biases[j]
        pos, neg = a_lo.clamp_min(0), a_lo.clamp_max(0)
        c_lo = c_lo + _mv(pos, k_l * b + b_l) + _mv(neg, k_u * b + b_u)
        new_lo = _through(pos, k_l, w) + _through(neg, k_u, w)
        pos, neg = a_hi.clamp_min(0), a_hi.clamp_max(0)
        c_hi = c_hi + _mv(pos, k_u * b + b_u) + _mv(neg, k_l * b + b_l)
        a_hi = _through(pos, k_u, w) + _through(neg, k_l, w)
        a_lo = new_lo
    if a_lo.dim() == 2:  # no hidden layer below: the spec over the input itself
        a_lo = a_lo.expand(lo.shape[0], -1, -1)
        a_hi = a_hi.expand(lo.shape[0], -1, -1)
    centre, radius = (hi + lo) / 2, (hi - lo) / 2
    lower = c_lo + _mv(a_lo, centre) - _mv(a_lo.abs(), radius)
    upper = c_hi + _mv(a_hi, centre) + _mv(a_hi.abs(), radius)
    return lower, upper


def crown_bounds(net: Mlp, lo, hi, spec, slack: float = SLACK):
    """Sound (lower, upper) of ``spec @ net(x)`` over each box ``[lo, hi]`` (rows = boxes)."""
    lo, hi, spec = lo.double(), hi.double(), spec.double()
    pre: list = []
    i_lo, i_hi = lo, hi
    for layer in range(len(net.weights) - 1):
        eye = torch.eye(net.weights[layer].shape[0], dtype=torch.float64)
        p_lo, p_hi = _backward(net, layer, eye, lo, hi, pre)
        ibp_lo, ibp_hi = _linear_interval(net.weights[layer], net.biases[layer], i_lo, i_hi)
        p_lo, p_hi = p_lo.maximum(ibp_lo), p_hi.minimum(ibp_hi)
        pre.append((p_lo, p_hi))
        i_lo, i_hi = activate(net.activation, p_lo), activate(net.activation, p_hi)
    lower, upper = _backward(net, len(net.weights) - 1, spec, lo, hi, pre)
    out_lo, out_hi = _linear_interval(net.weights[-1], net.biases[-1], i_lo, i_hi)
    ibp_lo, ibp_hi = _linear_interval(
        spec, torch.zeros(len(spec), dtype=torch.float64), out_lo, out_hi
    )
    lower, upper = lower.maximum(ibp_lo), upper.minimum(ibp_hi)
    return lower - slack, upper + slack


def chunked_bounds(net: Mlp, lo, hi, spec, slack: float = SLACK, chunk: int | None = None):
    """``crown_bounds`` in chunks whose backward matrices stay within ~256 MB."""
    width = max(w.shape[0] for w in net.weights)
    chunk = chunk or max(64, int(2**25 // max(1, width * width)))
    parts = [
        crown_bounds(net, lo[i : i + chunk], hi[i : i + chunk], spec, slack)
        for i in range(0, len(lo), chunk)
    ]
    if not parts:
        empty = torch.empty(0, spec.shape[0], dtype=torch.float64)
        return empty, empty.clone()
    return torch.cat([p[0] for p in parts]), torch.cat([p[1] for p in parts])
