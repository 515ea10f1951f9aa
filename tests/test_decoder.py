"""DeepSDF decoder (Table 2 shapes, positional encoding, skip), losses and the model artefact."""

import json
import math
from pathlib import Path

import pytest
import torch
from touchsdf_recon.config_io import load_yaml
from touchsdf_recon.decoder import (
    Decoder,
    DecoderConfig,
    PositionalEncoding,
    flush_subnormals_,
    freeze_for_inference,
    subnormal_mask,
)
from touchsdf_recon.losses import clamped_l1, latent_regulariser
from touchsdf_recon.model_io import load_decoder, load_latents, save_model
from touchsdf_recon.train_deepsdf import load_spec

CONFIG_DIR = Path(__file__).resolve().parents[1] / "src" / "touchsdf_recon" / "config"
TINY = DecoderConfig(
    latent_size=8, hidden_width=64, num_layers=4, skip_layers=(2,), num_frequencies=4
)


def _linear_shapes(decoder):
    return [(layer.weight.shape[1], layer.weight.shape[0]) for layer in decoder.layers]


def test_paper_config_matches_table_2():
    spec = load_spec(CONFIG_DIR / "deepsdf_paper.yaml")
    cfg = spec.decoder
    assert cfg.input_size == 188 and cfg.encoding_size == 60 and cfg.latent_size == 128
    expected = [(188, 512), (512, 512), (512, 512), (512, 324), (512, 512),
                (512, 512), (512, 512), (512, 512), (512, 1)]
    assert cfg.layer_shapes() == expected
    decoder = Decoder(cfg)
    assert _linear_shapes(decoder) == expected, "built layers differ from Table 2"
    out = decoder(torch.rand(5, 3) * 2 - 1, torch.zeros(5, 128))
    assert out.shape == (5,) and torch.all(out.abs() < 1), "tanh output, one value per point"
    assert spec.training.lr_network == 1e-5 and spec.training.batch_points == 20864
    assert spec.training.clamp == 0.1 and spec.latent_fit.lr == 5e-4


def test_skip_layer_receives_the_input_again():
    torch.manual_seed(0)
    decoder = Decoder(DecoderConfig())
    seen = {}
    decoder.layers[4].register_forward_hook(lambda m, inp, out: seen.setdefault("x", inp[0]))
    xyz, z = torch.rand(7, 3), torch.randn(7, 128)
    decoder(xyz, z)
    x = seen["x"]
    assert x.shape == (7, 512)
    expected_tail = torch.cat([z, decoder.encoding(xyz)], dim=1)
    torch.testing.assert_close(x[:, 324:], expected_tail)
    assert torch.all(x[:, :324] >= 0), "first 324 values are the previous ReLU output"


def test_positional_encoding_known_values():
    enc = PositionalEncoding(num_frequencies=3, include_xyz=False)
    out = enc(torch.tensor([[0.0, 0.5, 0.25]]))
    assert out.shape == (1, 18)
    # layout [sin(pi p), cos(pi p), sin(2 pi p), cos(2 pi p), sin(4 pi p), cos(4 pi p)], p = xyz
    x, y, zc = 0.0, 0.5, 0.25
    want = []
    for i in range(3):
        f = 2.0**i * math.pi
        want += [math.sin(f * x), math.sin(f * y), math.sin(f * zc)]
        want += [math.cos(f * x), math.cos(f * y), math.cos(f * zc)]
    torch.testing.assert_close(out[0], torch.tensor(want), atol=1e-6, rtol=0)
    assert out[0, 1] == pytest.approx(1.0) and out[0, 3 + 0] == pytest.approx(1.0)
    with_xyz = PositionalEncoding(3, include_xyz=True)(torch.tensor([[0.1, 0.2, 0.3]]))
    torch.testing.assert_close(with_xyz[0, :3], torch.tensor([0.1, 0.2, 0.3]))
    raw = Decoder(DecoderConfig(positional_encoding=False, latent_size=4, hidden_width=32,
                                num_layers=2, skip_layers=()))
    assert raw.config.input_size == 7


def test_encoding_stays_float32_under_bf16_autocast():
    enc = PositionalEncoding(10, include_xyz=False)
    x = torch.tensor([[0.3, -0.7, 0.91]])
    with torch.autocast("cpu", dtype=torch.bfloat16):
        out = enc(x)
    assert out.dtype == torch.float32
    torch.testing.assert_close(out, enc(x))


def test_shared_latent_equals_per_point_latent():
    torch.manual_seed(1)
    decoder = Decoder(DecoderConfig(hidden_width=256)).eval()
    xyz, z = torch.rand(50, 3) * 2 - 1, torch.randn(128) * 0.1
    per_point = decoder(xyz, z.expand(50, -1))
    torch.testing.assert_close(decoder(xyz, z), per_point, atol=1e-5, rtol=1e-4)
    with pytest.raises(ValueError, match="latent"):
        decoder(xyz, torch.zeros(5))


def test_freeze_for_inference_keeps_outputs():
    torch.manual_seed(2)
    decoder = Decoder(TINY).eval()
    xyz, z = torch.rand(20, 3), torch.randn(8)
    before = decoder(xyz, z).detach()
    frozen = freeze_for_inference(decoder)
    torch.testing.assert_close(frozen(xyz, z), before, atol=1e-6, rtol=1e-5)
    assert not any(p.requires_grad for p in frozen.parameters())


def test_freezing_flushes_subnormal_weights_and_keeps_outputs_exact():
    # trained weights decay into float32's subnormal range, which slows CPU matrix products
    torch.manual_seed(3)
    decoder = Decoder(TINY).eval()
    freeze_for_inference(decoder)
    with torch.no_grad():
        weight = decoder.layers[1].weight
        weight[0, :5] = torch.tensor([1e-39, -3e-41, 1e-45, 2e-38, 0.0])
    xyz, z = torch.rand(64, 3) * 2 - 1, torch.randn(8)
    before = decoder(xyz, z).detach()
    assert flush_subnormals_(weight) == 3, "1e-39, -3e-41 and 1e-45 are subnormal in float32"
    assert weight[0, :5].tolist() == [0.0, 0.0, 0.0, pytest.approx(2e-38), 0.0]
    assert torch.equal(decoder(xyz, z), before), "flushing subnormals must not change outputs"
    assert flush_subnormals_(torch.arange(4)) == 0  # integer tensors have none


def test_the_shipped_decoder_has_no_subnormal_weights_once_frozen():
    decoder, _ = load_decoder(CONFIG_DIR.parent / "models" / "deepsdf_cpu")
    had = sum(int(subnormal_mask(p).sum()) for p in decoder.parameters())
    frozen = freeze_for_inference(decoder)
    left = sum(int(subnormal_mask(p).sum()) for p in frozen.parameters())
    assert left == 0, f"{left} subnormal weights left after freezing (had {had} before)"


def test_bad_configs_are_rejected():
    with pytest.raises(ValueError, match="skip layer"):
        DecoderConfig(skip_layers=(8,))
    with pytest.raises(ValueError, match="hidden_width"):
        DecoderConfig(hidden_width=128)  # 128 - 188 < 0 before the skip
    with pytest.raises(ValueError, match="dropout"):
        DecoderConfig(dropout=1.0)


def test_clamped_l1_and_latent_regulariser():
    pred = torch.tensor([0.3, 0.05, -0.5, 0.0])
    target = torch.tensor([0.05, 0.3, -0.2, 0.02])
    # clamped to +-0.1: |0.1-0.05|, |0.05-0.1|, |-0.1+0.1|, |0-0.02|
    assert float(clamped_l1(pred, target, 0.1)) == pytest.approx((0.05 + 0.05 + 0.0 + 0.02) / 4)
    assert float(clamped_l1(torch.tensor([5.0]), torch.tensor([0.2]), 0.1)) == 0.0
    with pytest.raises(ValueError, match="shape"):
        clamped_l1(pred, target[:2], 0.1)
    z = torch.tensor([[3.0, 4.0], [0.0, 0.0]])
    assert float(latent_regulariser(z, 0.5)) == pytest.approx(0.5 * (25.0 + 0.0) / 2)
    assert float(latent_regulariser(torch.tensor([1.0, 2.0]), 1.0)) == pytest.approx(5.0)


def test_model_artefact_roundtrip_and_errors(tmp_path):
    torch.manual_seed(3)
    decoder = Decoder(TINY)
    latents = torch.randn(2, 8)
    save_model(tmp_path, decoder, latents, ["mug:0", "bowl:1"], {"note": "test"})
    loaded, card = load_decoder(tmp_path)
    xyz = torch.rand(10, 3)
    torch.testing.assert_close(loaded(xyz, latents[0]), decoder.eval()(xyz, latents[0]))
    assert card["note"] == "test" and card["decoder"]["hidden_width"] == 64
    lat, ids = load_latents(tmp_path)
    assert ids == ["mug:0", "bowl:1"] and torch.equal(lat, latents)
    torch.load(tmp_path / "decoder.pt", weights_only=True)  # plain state dict

    card_path = tmp_path / "card.json"
    bad = json.loads(card_path.read_text())
    bad["decoder"]["hidden_width"] = 96
    card_path.write_text(json.dumps(bad))
    with pytest.raises(ValueError, match="decoder.pt does not match"):
        load_decoder(tmp_path)
    bad["decoder"]["hidden_widht"] = 96
    card_path.write_text(json.dumps(bad))
    with pytest.raises(ValueError, match="card.json"):
        load_decoder(tmp_path)
    card_path.write_text("{not json")
    with pytest.raises(ValueError, match="card.json"):
        load_decoder(tmp_path)
    save_model(tmp_path, decoder, latents, ["mug:0", "bowl:1"], {})
    (tmp_path / "decoder.pt").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="decoder.pt"):
        load_decoder(tmp_path)
    (tmp_path / "decoder.pt").unlink()
    with pytest.raises(ValueError, match="missing file .*decoder.pt"):
        load_decoder(tmp_path)


def test_shipped_yaml_files_parse():
    for name in ("deepsdf_paper.yaml", "deepsdf_cpu.yaml"):
        spec = load_spec(CONFIG_DIR / name)
        Decoder(spec.decoder)
    assert "sampling" in load_yaml(CONFIG_DIR / "sdf_data.yaml")


def test_shipped_cpu_model_matches_its_config():
    model_dir = CONFIG_DIR.parent / "models" / "deepsdf_cpu"
    if not (model_dir / "card.json").is_file():
        pytest.skip("no shipped cpu model (train_deepsdf has not been run)")
    decoder, card = load_decoder(model_dir)
    spec = load_spec(CONFIG_DIR / "deepsdf_cpu.yaml")
    assert decoder.config == spec.decoder, "shipped decoder.pt is not the deepsdf_cpu.yaml decoder"
    assert card["spec_digest"] == spec.digest(), "deepsdf_cpu.yaml changed since training"
    latents, ids = load_latents(model_dir)
    assert latents.shape == (len(ids), spec.decoder.latent_size)
    assert ids == list(spec.data.objects), "the training objects must be the spec's"
    from touchsdf_objects.mesh_sources import real_objects

    split = {o.spec: o.split for o in real_objects()}
    procedural = [s for s in ids if s not in split]
    assert len(procedural) == 150 and all(int(s.split(":")[1]) < 500 for s in procedural), \
        "procedural training objects must be instances 0..499"
    assert {split[s] for s in ids if s in split} == {"train"}, "a real test mesh was trained on"
