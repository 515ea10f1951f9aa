"""Train the DeepSDF auto-decoder: decoder weights and one latent code per training object, jointly.

An experiment is a folder holding ``spec.yaml`` (like DeepSDF's specs.json) that defines it
fully: data, decoder architecture, optimiser recipe (and the recommended test-time fit and
meshing settings, copied into the model card). Running ``train_deepsdf --experiment DIR``
trains, checkpoints atomically every ``checkpoint_every`` epochs to
``DIR/checkpoints/latest.pt`` and resumes from there when rerun; at the end it writes the
shipped artefact ``decoder.pt``, ``latents.pt`` and ``card.json`` into DIR.

Each epoch draws ``samples_per_shape`` samples of every object (half inside, half outside
when ``balance_signs``), shuffles them all and walks through batches of ``batch_points``
points. Loss per batch: clamped L1 + code_reg_lambda * min(1, epoch / warmup) * mean ||z||^2
(DeepSDF's prior; squared norm as in its eq. 9). ReduceLROnPlateau on the epoch loss scales
both learning rates. Epoch ``e``'s sample draw is seeded by (seed, e), so a resumed run
draws exactly what an uninterrupted one would.

``--category CAT`` (with ``--spec``) makes a one-category model (appendix Table 5 of the paper):
the experiment's spec.yaml is written with ``data.objects`` listing that category's objects, so
the folder still defines the model fully.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from touchsdf_common.cli import interruptible
from touchsdf_common.files import atomic_copy, atomic_write_text

from .config_io import dataclass_from_dict, dataclass_to_dict, load_yaml
from .decoder import Decoder, DecoderConfig
from .latent_fit import FitConfig
from .losses import clamped_l1, latent_regulariser
from .meshing import MeshingConfig
from .model_io import save_model, torch_load_checked, torch_save_atomic
from .precision import Bf16Setting, check_bf16, decoder_autocast, use_bf16
from .sdf_data import MANIFEST_FILE, load_samples, object_file_name, sample_balanced

SPEC_FILE = "spec.yaml"
CHECKPOINT = Path("checkpoints") / "latest.pt"


@dataclass(frozen=True)
class DataConfig:
    """Where the SDF samples are (folder written by make_sdf_dataset)."""

    dir: str = "data/sdf"  # relative paths are relative to the working directory
    objects: tuple[str, ...] = ()  # subset of the dataset's object specs; empty = all


@dataclass(frozen=True)
class DeepSDFTrainConfig:
    """Optimiser recipe."""

    epochs: int = 150
    batch_points: int = 20864  # points per optimiser step
    samples_per_shape: int = 35000  # samples drawn from each object per epoch
    balance_signs: bool = True  # half sdf < 0, half sdf >= 0 per object (DeepSDF)
    lr_network: float = 1e-5  # Adam, decoder weights
    lr_latent: float = 1e-3  # Adam, latent codes
    lr_factor: float = 0.9  # ReduceLROnPlateau factor (on the epoch loss)
    lr_patience: int = 10  # ReduceLROnPlateau patience, epochs
    clamp: float = 0.1  # clamped L1 delta (normalised frame units)
    latent_init_std: float = 0.01  # latent codes start as N(0, std^2)
    code_reg_lambda: float = 1e-4  # weight of ||z||^2
    code_reg_warmup_epochs: int = 100  # regulariser weight ramps as min(1, epoch / this)
    bf16: Bf16Setting = False  # bfloat16 autocast on CPU: true, false or auto (precision.py)
    checkpoint_every: int = 10  # epochs between checkpoints
    num_threads: int = 0  # torch threads; 0 = leave torch's default
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("epochs", "batch_points", "samples_per_shape", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"training.{name} must be >= 1, got {getattr(self, name)}")
        for name in ("lr_network", "lr_latent", "clamp", "latent_init_std"):
            if not getattr(self, name) > 0:
                raise ValueError(f"training.{name} must be > 0, got {getattr(self, name)}")
        if not 0 < self.lr_factor < 1:
            raise ValueError(f"training.lr_factor must be in (0, 1), got {self.lr_factor}")
        if self.code_reg_lambda < 0 or self.code_reg_warmup_epochs < 0 or self.num_threads < 0:
            raise ValueError("code_reg_lambda, code_reg_warmup_epochs, num_threads must be >= 0")
        check_bf16(self.bf16, "training.bf16")


@dataclass(frozen=True)
class ExperimentSpec:
    """Everything that defines a DeepSDF model (the experiment's spec.yaml)."""

    data: DataConfig = field(default_factory=DataConfig)
    decoder: DecoderConfig = field(default_factory=DecoderConfig)
    training: DeepSDFTrainConfig = field(default_factory=DeepSDFTrainConfig)
    latent_fit: FitConfig = field(default_factory=FitConfig)
    meshing: MeshingConfig = field(default_factory=MeshingConfig)

    def to_dict(self) -> dict[str, Any]:
        return {
            "data": dataclass_to_dict(self.data),
            "decoder": dataclass_to_dict(self.decoder),
            "training": dataclass_to_dict(self.training),
            "latent_fit": dataclass_to_dict(self.latent_fit),
            "meshing": dataclass_to_dict(self.meshing),
        }

    def digest(self) -> str:
        """Hash of what the weights depend on (data, decoder, training except thread count)."""
        d = self.to_dict()
        d["training"].pop("num_threads")
        key = json.dumps({k: d[k] for k in ("data", "decoder", "training")}, sort_keys=True)
        return hashlib.sha256(key.encode()).hexdigest()[:16]


def spec_from_dict(raw: dict[str, Any], where: str) -> ExperimentSpec:
    """ExperimentSpec from a mapping; unknown sections or keys are errors."""
    sections = {"data", "decoder", "training", "latent_fit", "meshing"}
    unknown = sorted(set(raw) - sections)
    if unknown:
        raise ValueError(f"{where}: unknown section(s) {unknown}; allowed: {sorted(sections)}")
    return ExperimentSpec(
        data=dataclass_from_dict(DataConfig, raw.get("data"), f"{where}:data"),
        decoder=dataclass_from_dict(DecoderConfig, raw.get("decoder"), f"{where}:decoder"),
        training=dataclass_from_dict(DeepSDFTrainConfig, raw.get("training"), f"{where}:training"),
        latent_fit=dataclass_from_dict(FitConfig, raw.get("latent_fit"), f"{where}:latent_fit"),
        meshing=dataclass_from_dict(MeshingConfig, raw.get("meshing"), f"{where}:meshing"),
    )


def load_spec(path: str | os.PathLike) -> ExperimentSpec:
    """ExperimentSpec from a YAML file (config/deepsdf_*.yaml or an experiment's spec.yaml)."""
    return spec_from_dict(load_yaml(path), str(path))


@dataclass
class TrainingData:
    """All objects' samples in memory (35000 x 16 bytes each)."""

    specs: list[str]
    xyz: list[np.ndarray]
    sdf: list[np.ndarray]
    data_seed: int | None
    sampling: dict[str, Any] | None


def load_training_data(data: DataConfig) -> TrainingData:
    """Read the dataset folder's manifest and each object's samples (ValueError if missing)."""
    root = Path(data.dir)
    manifest_path = root / MANIFEST_FILE
    manifest: dict[str, Any] = {}
    if manifest_path.is_file():
        try:
            manifest = json.loads(manifest_path.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{manifest_path} is not valid JSON: {exc}") from None
    available = [o["spec"] for o in manifest.get("objects", [])]
    specs = list(data.objects) or available
    if not specs:
        raise ValueError(f"no objects: {manifest_path} missing or empty and data.objects not set")
    xyz, sdf = [], []
    for spec in specs:
        samples, _ = load_samples(root / object_file_name(spec))
        xyz.append(samples.xyz)
        sdf.append(samples.sdf)
    return TrainingData(specs, xyz, sdf, manifest.get("seed"), manifest.get("sampling"))


def epoch_samples(
    td: TrainingData, cfg: DeepSDFTrainConfig, epoch: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(xyz (M,3), sdf (M,), object index (M,)) for one epoch, shuffled; seeded by (seed, epoch)."""
    rng = np.random.default_rng([cfg.seed, epoch])
    xs, ss, ids = [], [], []
    for i, (x, s) in enumerate(zip(td.xyz, td.sdf, strict=True)):
        if cfg.balance_signs:
            idx = sample_balanced(s, cfg.samples_per_shape, rng)
        elif cfg.samples_per_shape >= len(s):
            idx = np.arange(len(s))
        else:
            idx = rng.choice(len(s), size=cfg.samples_per_shape, replace=False)
        xs.append(x[idx])
        ss.append(s[idx])
        ids.append(np.full(len(idx), i, dtype=np.int64))
    perm = rng.permutation(sum(len(i) for i in ids))
    return np.concatenate(xs)[perm], np.concatenate(ss)[perm], np.concatenate(ids)[perm]


def category_objects(data: DataConfig, category: str) -> tuple[str, ...]:
    """The objects of ``data`` (its list, else the whole manifest) whose samples are of ``category``.

    The category comes from each sample file's metadata (written by make_sdf_dataset), not from
    the spec string, so ShapeNet and pybullet objects are selected the same way.
    """
    root = Path(data.dir)
    candidates = data.objects
    if not candidates:
        manifest_path = root / MANIFEST_FILE
        try:
            manifest = json.loads(manifest_path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"cannot read {manifest_path}: {exc}") from None
        candidates = tuple(o["spec"] for o in manifest.get("objects", []))
    chosen, seen = [], set()
    for spec in candidates:
        path = root / object_file_name(spec)
        try:
            with np.load(path, allow_pickle=False) as npz:  # reads only the metadata array
                cat = json.loads(str(npz["meta"])).get("category")
        except (OSError, KeyError, ValueError) as exc:
            raise ValueError(f"cannot read the metadata of {path}: {exc}") from None
        seen.add(str(cat))
        if cat == category:
            chosen.append(spec)
    if not chosen:
        raise ValueError(
            f"no objects of category {category!r} in {root}; categories there: {sorted(seen)}"
        )
    return tuple(chosen)


def prepare_experiment(
    experiment: str | os.PathLike, spec_file: str | None, category: str | None = None
) -> ExperimentSpec:
    """Create the experiment folder from ``spec_file`` or read its existing spec.yaml.

    Giving a spec file for an experiment that already has a different spec is an error:
    an experiment's checkpoints always belong to exactly one spec. ``category`` restricts the
    spec file's objects to one category and writes the resulting spec (so rerunning the same
    command resumes; the same folder with another category is refused like any other change).
    """
    exp = Path(experiment)
    target = exp / SPEC_FILE
    if category is not None and spec_file is None:
        raise ValueError("--category needs --spec: it defines a new experiment from a spec file")
    wanted: ExperimentSpec | None = None
    if spec_file is not None:
        wanted = load_spec(spec_file)
        if category is not None:
            objects = category_objects(wanted.data, category)
            wanted = dataclasses.replace(
                wanted, data=dataclasses.replace(wanted.data, objects=objects)
            )
    if target.is_file():
        spec = load_spec(target)
        if wanted is not None and wanted.digest() != spec.digest():
            what = f"{spec_file} restricted to {category}" if category else spec_file
            raise ValueError(
                f"{target} already defines this experiment and differs from {what}; "
                "use a new experiment folder"
            )
        return spec
    if wanted is None or spec_file is None:
        raise ValueError(f"{target} does not exist; pass --spec to create the experiment")
    exp.mkdir(parents=True, exist_ok=True)
    if category is None:
        atomic_copy(spec_file, target)
    else:
        header = (
            f"# Written by train_deepsdf --spec {spec_file} --category {category}:\n"
            f"# that spec with data.objects = the {len(wanted.data.objects)} {category} objects.\n"
        )
        atomic_write_text(target, header + yaml.safe_dump(wanted.to_dict(), sort_keys=False))
    return wanted


def train(experiment: str | os.PathLike, spec: ExperimentSpec, progress: bool = True) -> dict:
    """Train (or resume) the experiment; returns the model card written to DIR/card.json."""
    from tqdm import tqdm

    exp = Path(experiment)
    cfg = spec.training
    if cfg.num_threads:
        torch.set_num_threads(cfg.num_threads)
    td = load_training_data(spec.data)
    num_objects = len(td.specs)
    torch.manual_seed(cfg.seed)
    decoder = Decoder(spec.decoder)
    latents = torch.nn.Parameter(
        torch.randn(num_objects, spec.decoder.latent_size) * cfg.latent_init_std
    )
    opt = torch.optim.Adam(
        [
            {"params": list(decoder.parameters()), "lr": cfg.lr_network},
            {"params": [latents], "lr": cfg.lr_latent},
        ]
    )
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(
        opt, factor=cfg.lr_factor, patience=cfg.lr_patience
    )
    history: list[dict[str, float]] = []
    start_epoch, elapsed = 0, 0.0
    ckpt_path = exp / CHECKPOINT
    if ckpt_path.is_file():
        ckpt = torch_load_checked(ckpt_path)
        wanted = ("spec_digest", "objects", "decoder", "latents", "optimizer", "scheduler",
                  "torch_rng", "epoch", "elapsed_s", "history")
        missing = [k for k in wanted if k not in ckpt] if isinstance(ckpt, dict) else wanted
        if missing:
            raise ValueError(f"{ckpt_path} is not a training checkpoint (no {', '.join(missing)}); "
                             "delete it to train from scratch")
        if ckpt.get("spec_digest") != spec.digest() or ckpt.get("objects") != td.specs:
            raise ValueError(f"{ckpt_path} was written for a different spec or object list")
        decoder.load_state_dict(ckpt["decoder"])
        with torch.no_grad():
            latents.copy_(ckpt["latents"])
        opt.load_state_dict(ckpt["optimizer"])
        sched.load_state_dict(ckpt["scheduler"])
        torch.set_rng_state(ckpt["torch_rng"])
        start_epoch, elapsed, history = ckpt["epoch"], ckpt["elapsed_s"], list(ckpt["history"])

    def checkpoint(epoch: int) -> None:
        torch_save_atomic(
            {
                "epoch": epoch,  # number of finished epochs
                "decoder": decoder.state_dict(),
                "latents": latents.detach().clone(),
                "optimizer": opt.state_dict(),
                "scheduler": sched.state_dict(),
                "torch_rng": torch.get_rng_state(),
                "elapsed_s": elapsed,
                "history": history,
                "spec_digest": spec.digest(),
                "objects": td.specs,
            },
            ckpt_path,
        )

    bar = tqdm(
        range(start_epoch, cfg.epochs), initial=start_epoch, total=cfg.epochs,
        desc="deepsdf", unit="epoch", disable=not progress,
    )
    decoder.train()
    bf16 = use_bf16(cfg.bf16)  # resolved once, not per batch
    for epoch in bar:
        t0 = time.perf_counter()
        xyz, sdf, ids = epoch_samples(td, cfg, epoch)
        xyz_t, sdf_t, ids_t = torch.from_numpy(xyz), torch.from_numpy(sdf), torch.from_numpy(ids)
        reg = cfg.code_reg_lambda * (
            min(1.0, epoch / cfg.code_reg_warmup_epochs) if cfg.code_reg_warmup_epochs else 1.0
        )
        tot_loss, tot_l1, tot_n = 0.0, 0.0, 0
        for start in range(0, len(xyz_t), cfg.batch_points):
            sl = slice(start, start + cfg.batch_points)
            z = latents[ids_t[sl]]
            with decoder_autocast(bf16):
                pred = decoder(xyz_t[sl], z)
            l1 = clamped_l1(pred, sdf_t[sl], cfg.clamp)
            loss = l1 + latent_regulariser(z, reg)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            b = len(z)
            tot_loss += float(loss.detach()) * b
            tot_l1 += float(l1.detach()) * b
            tot_n += b
        epoch_loss = tot_loss / tot_n
        if not math.isfinite(epoch_loss):
            raise ValueError(f"training diverged at epoch {epoch} (loss {epoch_loss})")
        sched.step(epoch_loss)
        elapsed += time.perf_counter() - t0
        history.append(
            {
                "epoch": epoch + 1,
                "loss": epoch_loss,
                "l1": tot_l1 / tot_n,
                "lr_network": opt.param_groups[0]["lr"],
                "lr_latent": opt.param_groups[1]["lr"],
                "latent_norm": float(latents.detach().norm(dim=1).mean()),
                "elapsed_s": elapsed,
            }
        )
        bar.set_postfix(loss=f"{epoch_loss:.5f}", l1=f"{tot_l1 / tot_n:.5f}")
        if (epoch + 1) % cfg.checkpoint_every == 0 or epoch + 1 == cfg.epochs:
            checkpoint(epoch + 1)
    bar.close()

    card = {
        "format": "touchsdf_recon.deepsdf/1",
        "spec": spec.to_dict(),
        "spec_digest": spec.digest(),
        "data": {"dir": spec.data.dir, "seed": td.data_seed, "sampling": td.sampling},
        "objects": td.specs,
        "history": history,
        "epochs": len(history),
        "final_loss": history[-1]["loss"] if history else None,
        "final_l1": history[-1]["l1"] if history else None,
        "training_time_s": elapsed,
        "torch_threads": torch.get_num_threads(),
        "torch_version": torch.__version__,
        "latent_fit": dataclass_to_dict(spec.latent_fit),
        "meshing": dataclass_to_dict(spec.meshing),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    save_model(exp, decoder, latents.detach(), td.specs, card)
    return json.loads((exp / "card.json").read_text())


@interruptible("train_deepsdf", "the last checkpoint is kept: rerun the same command to resume")
def main(argv: list[str] | None = None) -> int:
    """CLI: ``train_deepsdf --experiment DIR [--spec config/deepsdf_cpu.yaml [--category mug]]``."""
    parser = argparse.ArgumentParser(
        prog="train_deepsdf", description="Train (or resume) a DeepSDF auto-decoder experiment."
    )
    parser.add_argument("--experiment", required=True, help="experiment folder (spec.yaml inside)")
    parser.add_argument("--spec", default=None, help="spec YAML to create the experiment from")
    parser.add_argument(
        "--threads", type=int, default=None,
        help="torch threads, overriding training.num_threads (results do not depend on it "
        "beyond rounding; 1 is often faster on a machine shared with other jobs)",
    )
    parser.add_argument(
        "--category", default=None,
        help="with --spec: train on that category's objects only (one model per category)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    args = parser.parse_args(argv)
    try:
        spec = prepare_experiment(args.experiment, args.spec, args.category)
        if args.threads is not None:
            if args.threads < 1:
                raise ValueError(f"--threads must be >= 1, got {args.threads}")
            spec = dataclasses.replace(
                spec, training=dataclasses.replace(spec.training, num_threads=args.threads)
            )
        card = train(args.experiment, spec, progress=not args.no_progress)
    except (ValueError, OSError) as exc:
        print(f"train_deepsdf: error: {exc}", file=sys.stderr)
        return 1
    print(
        f"train_deepsdf: {card['epochs']} epochs, final loss {card['final_loss']:.6f}, "
        f"{card['training_time_s']:.0f} s; model in {args.experiment}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
