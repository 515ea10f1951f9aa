"""DeepSDF auto-decoder of TouchSDF (Table 2): f(latent code, gamma(x)) -> signed distance.

Reading of Table 2 used here (the one that reproduces its stated shapes):

* input = [latent code (128), gamma(x) (60)] = 188 values; gamma(x) holds
  sin(2^(i-1) pi p) and cos(2^(i-1) pi p) for i = 1..10 and p in (x, y, z);
* 8 hidden fully-connected layers of width 512, each followed by ReLU; layer index 4
  (0-based, i.e. the 5th linear layer, DeepSDF's ``latent_in = [4]``) is a skip layer: its
  input is the previous layer's output concatenated with the 188-D input again, so the
  layer *before* it (index 3) outputs 512 - 188 = 324 values and every hidden layer sees a
  512-D input and gives a 512-D output;
* a final linear layer 512 -> 1 followed by tanh.

So the linear layers are 188->512, 512->512, 512->512, 512->324, (324+188)->512,
512->512, 512->512, 512->512, 512->1. Weight normalisation (as in DeepSDF and the
TouchSDF code) and dropout are options; everything is set by :class:`DecoderConfig`.

The forward pass accepts either one latent code per point (training, many shapes per
batch) or one shared latent code (test-time fit and meshing); the shared path multiplies
the latent once instead of once per point, which is exact and cheaper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn
from torch.nn.functional import dropout, linear, relu


@dataclass(frozen=True)
class DecoderConfig:
    """Architecture of the decoder (everything the weights' shapes depend on)."""

    latent_size: int = 128  # length of the latent code z
    hidden_width: int = 512  # width of every hidden layer
    num_layers: int = 8  # hidden fully-connected layers (the output layer is extra)
    skip_layers: tuple[int, ...] = (4,)  # 0-based hidden layers whose input is [h, input]
    positional_encoding: bool = True  # gamma(x) instead of raw xyz
    num_frequencies: int = 10  # L in gamma: frequencies 2^0 pi .. 2^(L-1) pi
    include_xyz: bool = False  # also feed raw xyz (metres-free, normalised frame) next to gamma
    weight_norm: bool = True  # weight normalisation on every linear layer
    dropout: float = 0.0  # dropout probability after each hidden ReLU (training only)
    output_tanh: bool = True  # tanh on the output (DeepSDF, TouchSDF)

    def __post_init__(self) -> None:
        if self.latent_size < 1:
            raise ValueError(f"latent_size must be >= 1, got {self.latent_size}")
        if self.num_layers < 1:
            raise ValueError(f"num_layers must be >= 1, got {self.num_layers}")
        if self.positional_encoding and self.num_frequencies < 1:
            raise ValueError(f"num_frequencies must be >= 1, got {self.num_frequencies}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout}")
        for s in self.skip_layers:
            if not 1 <= s < self.num_layers:
                raise ValueError(
                    f"skip layer {s} must be in 1..{self.num_layers - 1} (0-based hidden layers)"
                )
        if len(set(self.skip_layers)) != len(self.skip_layers):
            raise ValueError(f"skip_layers has duplicates: {self.skip_layers}")
        if self.skip_layers and self.hidden_width <= self.input_size:
            raise ValueError(
                f"hidden_width {self.hidden_width} must exceed the input size "
                f"{self.input_size} when skip layers are used"
            )

    @property
    def encoding_size(self) -> int:
        """Length of the point encoding (60 for Table 2)."""
        size = 6 * self.num_frequencies if self.positional_encoding else 0
        if self.include_xyz or not self.positional_encoding:
            size += 3
        return size

    @property
    def input_size(self) -> int:
        """Latent + encoding (188 for Table 2)."""
        return self.latent_size + self.encoding_size

    def layer_shapes(self) -> list[tuple[int, int]]:
        """(in_features, out_features) of every linear layer, output layer last."""
        shapes = []
        for i in range(self.num_layers):
            fan_in = self.input_size if i == 0 else self.hidden_width
            fan_out = self.hidden_width
            if i + 1 in self.skip_layers:
                fan_out = self.hidden_width - self.input_size
            shapes.append((fan_in, fan_out))
        shapes.append((self.hidden_width, 1))
        return shapes


class PositionalEncoding(nn.Module):
    """gamma(p) = (sin(2^(i-1) pi p), cos(2^(i-1) pi p)), i = 1..L, per coordinate.

    Output layout for L frequencies: [sin(2^0 pi xyz), cos(2^0 pi xyz), sin(2^1 pi xyz), ...]
    (each entry 3 values x, y, z), optionally preceded by raw xyz. Always computed in float32
    (autocast off): at 2^9 pi the argument reaches ~1600 rad, which bf16 cannot represent.
    """

    def __init__(self, num_frequencies: int, include_xyz: bool, enabled: bool = True) -> None:
        super().__init__()
        self.enabled = enabled
        self.include_xyz = include_xyz or not enabled
        freqs = (2.0 ** torch.arange(num_frequencies if enabled else 0)) * math.pi
        self.register_buffer("freqs", freqs.to(torch.float32), persistent=False)

    def forward(self, xyz: torch.Tensor) -> torch.Tensor:
        if xyz.dim() != 2 or xyz.shape[1] != 3:
            raise ValueError(f"points must have shape (N, 3), got {tuple(xyz.shape)}")
        with torch.autocast(device_type=xyz.device.type, enabled=False):
            xyz = xyz.float()
            parts = [xyz] if self.include_xyz else []
            if self.enabled:
                angles = xyz[:, None, :] * self.freqs[None, :, None]  # (N, L, 3)
                enc = torch.stack((torch.sin(angles), torch.cos(angles)), dim=2)  # (N, L, 2, 3)
                parts.append(enc.reshape(xyz.shape[0], -1))
            return torch.cat(parts, dim=1) if len(parts) > 1 else parts[0]


class Decoder(nn.Module):
    """DeepSDF MLP: (points (N,3), latent (N,L) or (L,)) -> SDF (N,) in the normalised frame."""

    def __init__(self, config: DecoderConfig) -> None:
        super().__init__()
        self.config = config
        self.encoding = PositionalEncoding(
            config.num_frequencies, config.include_xyz, enabled=config.positional_encoding
        )
        layers = []
        shapes = config.layer_shapes()
        for i, (fan_in, fan_out) in enumerate(shapes):
            layer = nn.Linear(fan_in, fan_out)
            if i == len(shapes) - 1:
                # output starts near 0: a prediction beyond the loss clamp gets no gradient,
                # and a random output bias (up to 1/sqrt(width)) can exceed 0.1 everywhere
                nn.init.zeros_(layer.bias)
                with torch.no_grad():
                    layer.weight.mul_(0.1)
            if config.weight_norm:
                layer = nn.utils.parametrizations.weight_norm(layer)
            layers.append(layer)
        self.layers = nn.ModuleList(layers)
        self._skip = frozenset(config.skip_layers)

    def _first_linear(
        self, layer: nn.Linear, prefix: torch.Tensor | None, latent: torch.Tensor,
        enc: torch.Tensor, group: int = 0,
    ) -> torch.Tensor:
        """layer([prefix, latent, enc]) without materialising a shared latent N times.

        ``group`` > 0: ``latent`` is (K, L), one code per consecutive run of ``group`` points
        (batched hypotheses); its product is taken once per code, not once per point.
        """
        if latent.dim() == 2 and not group:
            parts = [latent, enc] if prefix is None else [prefix, latent, enc]
            return layer(torch.cat(parts, dim=1))
        weight = layer.weight
        off = 0 if prefix is None else prefix.shape[1]
        n_lat = latent.shape[-1]
        out = linear(enc, weight[:, off + n_lat :], layer.bias)
        if prefix is not None:
            out = out + linear(prefix, weight[:, :off])
        code = linear(latent, weight[:, off : off + n_lat])
        return out + (code.repeat_interleave(group, dim=0) if group else code)

    def forward(self, xyz: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        """SDF (N,) of points (N, 3) under one code (L,) or one code per point (N, L); or,
        for K hypotheses at once, SDF (K, M) of points (K, M, 3) under codes (K, L)."""
        cfg = self.config
        if xyz.dim() == 3:
            if latent.shape != (xyz.shape[0], cfg.latent_size) or xyz.shape[2] != 3:
                raise ValueError(
                    f"batched points (K, M, 3) need latents (K, {cfg.latent_size}), got points "
                    f"{tuple(xyz.shape)} and latents {tuple(latent.shape)}")
            k, m = xyz.shape[:2]
            return self._forward(xyz.reshape(k * m, 3), latent, group=m).reshape(k, m)
        if latent.dim() == 1:
            if latent.shape[0] != cfg.latent_size:
                raise ValueError(
                    f"latent must have {cfg.latent_size} values, got {latent.shape[0]}"
                )
        elif latent.dim() == 2:
            if latent.shape != (xyz.shape[0], cfg.latent_size):
                raise ValueError(
                    f"per-point latent must have shape ({xyz.shape[0]}, {cfg.latent_size}), "
                    f"got {tuple(latent.shape)}"
                )
        else:
            raise ValueError(f"latent must be 1-D or 2-D, got shape {tuple(latent.shape)}")
        return self._forward(xyz, latent)

    def _forward(self, xyz: torch.Tensor, latent: torch.Tensor, group: int = 0) -> torch.Tensor:
        cfg = self.config
        enc = self.encoding(xyz)
        latent = latent.float()
        h: torch.Tensor | None = None
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            if i == 0:
                h = self._first_linear(layer, None, latent, enc, group)
            elif i in self._skip:
                h = self._first_linear(layer, h, latent, enc, group)
            else:
                h = layer(h)
            if i < last:
                h = relu(h)
                if cfg.dropout > 0.0:
                    h = dropout(h, p=cfg.dropout, training=self.training)
        out = h[:, 0]
        return torch.tanh(out) if cfg.output_tanh else out


def subnormal_mask(tensor: torch.Tensor) -> torch.Tensor:
    """Where a floating-point tensor holds subnormal values (0 < |x| < finfo.tiny)."""
    return (tensor != 0) & (tensor.abs() < torch.finfo(tensor.dtype).tiny)


def flush_subnormals_(tensor: torch.Tensor) -> int:
    """Set the tensor's subnormal entries (0 < |x| < 1.2e-38 in float32) to 0; how many.

    Training leaves some weights decayed into that range (the shipped decoder: 1914 of its
    0.4 M). On CPUs that compute float32 without bf16 units, a matrix product whose
    operand holds subnormals runs far slower: 205 ms instead of 9.6 ms for a 2048 x 256 by
    256 x 256 product in the backward pass (benchmarks/bench_latent_fit.py, block "subnormals").
    Their products with activations of order 1 lie far below float32's rounding of any
    sum they join, so zeroing them leaves every output as it was.
    """
    if not tensor.is_floating_point():
        return 0
    subnormal = subnormal_mask(tensor)
    count = int(subnormal.sum())
    if count:
        with torch.no_grad():
            tensor.masked_fill_(subnormal, 0.0)
    return count


def freeze_for_inference(decoder: Decoder, flush_subnormals: bool = True) -> Decoder:
    """Eval mode, no parameter gradients, weight norm folded into plain weights, subnormal
    weights flushed to zero (all faster, outputs unchanged).

    Used by the test-time fit and meshing: the decoder is frozen there, so recomputing
    g * v / |v| on every forward pass is wasted work, and subnormal weights slow every
    float32 product that reads them (:func:`flush_subnormals_`; ``flush_subnormals=False``
    keeps them, for the benchmark that measures what they cost). Modifies and returns
    ``decoder``.
    """
    from torch.nn.utils import parametrize

    for layer in decoder.layers:
        if parametrize.is_parametrized(layer, "weight"):
            parametrize.remove_parametrizations(layer, "weight", leave_parametrized=True)
    for p in decoder.parameters():
        p.requires_grad_(False)
        if flush_subnormals:
            flush_subnormals_(p)
    return decoder.eval()
