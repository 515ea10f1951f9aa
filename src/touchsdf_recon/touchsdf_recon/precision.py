"""bfloat16 autocast where the CPU has bf16 matrix units, float32 elsewhere (``bf16: auto``).

bf16 autocast pays only where the CPU multiplies bf16 natively (Intel AMX or AVX512-BF16;
torch's oneDNN kernels use them). Elsewhere every bf16 matmul is emulated, slower than float32,
and the weights are cast again on every call. Measured on a 2-core Xeon with AVX-512 but
neither (docs/benchmarks.md, "Precision"): a 20-touch fit 80 s in bf16 against 45 s in
float32, a 128^3 mesh 4.5 s against 1.3 s; on the AMX machine the earlier tables ran on, bf16
was the faster. Most laptops have neither, so the shipped settings say ``auto``.
"""

from __future__ import annotations

import functools

import torch

Bf16Setting = bool | str  # true, false or "auto"


@functools.lru_cache(maxsize=1)
def native_bf16() -> bool:
    """Whether this CPU has bf16 matrix units (AMX tiles or AVX512-BF16)."""
    checks = ("_is_amx_tile_supported", "_is_avx512_bf16_supported")
    return any(bool(getattr(torch.cpu, name, lambda: False)()) for name in checks)


def check_bf16(setting: object, where: str = "bf16") -> None:
    """Raise ValueError unless ``setting`` is true, false or 'auto'."""
    if not (isinstance(setting, bool) or setting == "auto"):
        raise ValueError(f"{where} must be true, false or 'auto', got {setting!r}")


def use_bf16(setting: Bf16Setting) -> bool:
    """The autocast decision for a ``bf16`` setting: as given, or for 'auto' by the CPU."""
    check_bf16(setting)
    return native_bf16() if setting == "auto" else bool(setting)


def precision_label(setting: Bf16Setting) -> str:
    """'bf16' or 'float32' as ``setting`` resolves here, with '(auto)' when it was chosen."""
    name = "bf16" if use_bf16(setting) else "float32"
    return f"{name} (auto)" if setting == "auto" else name


def decoder_autocast(setting: Bf16Setting) -> torch.autocast:
    """CPU autocast in bf16 when ``setting`` resolves to it, else disabled (float32)."""
    return torch.autocast("cpu", dtype=torch.bfloat16, enabled=use_bf16(setting))
