"""bf16: auto picks bfloat16 autocast only where the CPU has bf16 matrix units (precision.py)."""

from __future__ import annotations

import pytest
import torch
from touchsdf_recon.config_io import dataclass_from_dict
from touchsdf_recon.latent_fit import FitConfig
from touchsdf_recon.meshing import MeshingConfig
from touchsdf_recon.reconstructor import ReconConfig

from touchsdf_recon import precision


@pytest.fixture
def cpu_flags(monkeypatch):
    """Set what torch reports of the CPU's AMX / AVX512-BF16 support."""

    def set_flags(amx: bool, avx512_bf16: bool) -> None:
        monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: amx)
        monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: avx512_bf16)
        precision.native_bf16.cache_clear()

    yield set_flags
    precision.native_bf16.cache_clear()


@pytest.mark.parametrize(("amx", "avx512_bf16", "expected"), [
    (False, False, False), (True, False, True), (False, True, True)])
def test_auto_follows_the_cpu(cpu_flags, amx, avx512_bf16, expected):
    cpu_flags(amx, avx512_bf16)
    assert precision.use_bf16("auto") is expected, (
        f"AMX {amx}, AVX512-BF16 {avx512_bf16}: auto should pick bf16={expected}")
    assert precision.precision_label("auto") == ("bf16" if expected else "float32") + " (auto)"


def test_explicit_settings_ignore_the_cpu(cpu_flags):
    cpu_flags(False, False)
    assert precision.use_bf16(True) is True and precision.use_bf16(False) is False
    cpu_flags(True, True)
    assert precision.use_bf16(False) is False, "bf16: false must stay float32 on an AMX CPU"


@pytest.mark.parametrize("bad", ["yes", "bf16", 1, None])
def test_bad_settings_are_rejected_with_their_name(bad):
    with pytest.raises(ValueError, match="bf16 must be true, false or 'auto'"):
        dataclass_from_dict(FitConfig, {"bf16": bad}, "card.json:latent_fit")
    with pytest.raises(ValueError, match="meshing bf16"):
        MeshingConfig(bf16=bad)


def test_shipped_settings_say_auto():
    """The shipped fit recipe and both meshings choose by the CPU (most laptops lack bf16
    units, where bf16 autocast is 1.8-3.6x slower than float32)."""
    from touchsdf_recon.reconstructor import Reconstructor

    config = ReconConfig.from_yaml()
    assert config.live_meshing.bf16 == "auto" and config.final_meshing.bf16 == "auto"
    assert Reconstructor(config).fit_config.bf16 == "auto", "card.json latent_fit.bf16"
