"""SDF training samples for DeepSDF (TouchSDF appendix) and the ``make_sdf_dataset`` CLI.

Per object, in the normalised frame (bounding box centred, diagonal 1): 5000 points uniform
in [-1, 1]^3, 20000 near the surface and 10000 uniform in a tight box around the object,
each with its exact signed distance (libigl, winding-number sign: negative inside).

Near-surface noise: DeepSDF perturbs surface samples with Gaussian noise of variance 0.0025
and 0.00025 (std 0.05 and 0.0158) for shapes normalised to the unit sphere (radius 1). Our
frame is half that size (bbox diagonal 1 -> radius <= 0.5), so the stds scale to 0.025 and
0.0079; half the near-surface points get each. The samples are stored as they fall (the far
field is mostly positive); sign balance is applied when drawing training batches
(:func:`sample_balanced`), as DeepSDF does with its separate pos/neg arrays.

Storage: one ``.npz`` per object with float32 ``xyz`` (N, 3), float32 ``sdf`` (N,) and uint8
``group`` (N,) (0 uniform, 1 near surface, 2 tight box): 35000 x 17 bytes = 0.6 MB. float32
because float16 would quantise xyz to ~5e-4 near |x| = 1, larger than the 0.0079 noise
band's resolution needs. Each object's RNG is seeded from (dataset seed, CRC32 of its spec),
so results do not depend on order, worker count or which objects were already written.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import sys
import time
import zipfile
import zlib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from touchsdf_common.cli import interruptible, pool_worker_signals
from touchsdf_common.files import atomic_write, atomic_write_text

from .config_io import dataclass_from_dict, dataclass_to_dict, load_yaml
from .metrics import sample_surface

GROUP_UNIFORM = 0
GROUP_NEAR_SURFACE = 1
GROUP_TIGHT_BOX = 2
MANIFEST_FILE = "dataset.json"


@dataclass(frozen=True)
class SamplingConfig:
    """How many SDF samples per object, and where (normalised frame units)."""

    num_uniform: int = 5000  # uniform in [-uniform_half_extent, uniform_half_extent]^3
    num_near_surface: int = 20000  # surface samples + Gaussian noise, split over the stds
    num_tight_box: int = 10000  # uniform in the object's bbox padded by tight_box_margin
    near_surface_stds: tuple[float, ...] = (0.025, 0.0079)  # DeepSDF's, scaled by 0.5
    tight_box_margin: float = 0.05  # padding of the bbox on every side
    uniform_half_extent: float = 1.0  # the SDF domain [-1, 1]^3
    max_faces: int = 10000  # passed to touchsdf_objects.objects.load_object

    def __post_init__(self) -> None:
        for name in ("num_uniform", "num_near_surface", "num_tight_box"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.total == 0:
            raise ValueError("at least one SDF sample per object is needed")
        if not self.near_surface_stds or any(s <= 0 for s in self.near_surface_stds):
            raise ValueError(f"near_surface_stds must be positive, got {self.near_surface_stds}")
        if self.tight_box_margin < 0 or self.uniform_half_extent <= 0:
            raise ValueError("tight_box_margin must be >= 0 and uniform_half_extent > 0")

    @property
    def total(self) -> int:
        return self.num_uniform + self.num_near_surface + self.num_tight_box


@dataclass(frozen=True)
class DataSpec:
    """A dataset: which objects (spec strings such as "mug:17") and how to sample them."""

    seed: int = 0
    objects: tuple[str, ...] = ()
    sampling: SamplingConfig = field(default_factory=SamplingConfig)


@dataclass(frozen=True)
class SdfSamples:
    """SDF samples of one object in the normalised frame."""

    xyz: np.ndarray  # (N, 3) float32
    sdf: np.ndarray  # (N,) float32, negative inside
    group: np.ndarray  # (N,) uint8, GROUP_* constants


def signed_distance(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Exact signed distance of points to a watertight mesh (negative inside), float64 (N,).

    The sign is the generalised winding number's, not the pseudonormal's: far from some
    procedural meshes (mug:1000, guitar:3) the pseudonormal sign was wrong for about 0.02 % of
    uniform box points, some of them outside the mesh's bounding box (|d| 0.15-0.97 at
    diagonal 1; tests/test_sdf_data.py), at about the same cost."""
    import igl

    p = np.ascontiguousarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {p.shape}")
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    s, _, _, _ = igl.signed_distance(
        p, v, f, sign_type=igl.SIGNED_DISTANCE_TYPE_WINDING_NUMBER
    )
    return np.asarray(s, dtype=np.float64)


def mesh_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Signed volume (positive for outward-wound closed meshes)."""
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]
    return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0)


def sample_sdf(
    vertices: np.ndarray,
    faces: np.ndarray,
    config: SamplingConfig,
    seed: int | np.random.SeedSequence,
) -> SdfSamples:
    """Draw the uniform / near-surface / tight-box samples of one mesh and their exact SDF."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise ValueError(f"need a triangle mesh, got vertices {v.shape} and faces {f.shape}")
    if not mesh_volume(v, f) > 0:
        raise ValueError("mesh has non-positive volume: not closed or faces wound inwards")
    rng = np.random.default_rng(seed)
    parts: list[np.ndarray] = []
    groups: list[np.ndarray] = []

    e = config.uniform_half_extent
    parts.append(rng.uniform(-e, e, size=(config.num_uniform, 3)))
    groups.append(np.full(config.num_uniform, GROUP_UNIFORM, np.uint8))

    if config.num_near_surface:
        surf_seed = int(rng.integers(2**63))
        surface = sample_surface(v, f, config.num_near_surface, seed=surf_seed)
        stds = np.asarray(config.near_surface_stds)
        which = np.arange(config.num_near_surface) % len(stds)  # equal share per std
        surface += rng.normal(size=surface.shape) * stds[which][:, None]
        parts.append(surface)
        groups.append(np.full(config.num_near_surface, GROUP_NEAR_SURFACE, np.uint8))

    lo = v.min(axis=0) - config.tight_box_margin
    hi = v.max(axis=0) + config.tight_box_margin
    parts.append(rng.uniform(lo, hi, size=(config.num_tight_box, 3)))
    groups.append(np.full(config.num_tight_box, GROUP_TIGHT_BOX, np.uint8))

    xyz = np.concatenate(parts, axis=0)
    sdf = signed_distance(xyz, v, f)
    return SdfSamples(
        xyz=xyz.astype(np.float32), sdf=sdf.astype(np.float32), group=np.concatenate(groups)
    )


def sample_balanced(sdf: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of n samples, half with sdf < 0 and half with sdf >= 0 (DeepSDF's batches).

    Draws without replacement while a side has enough samples, with replacement otherwise;
    if one side is empty the other side fills all n.
    """
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    neg = np.flatnonzero(sdf < 0)
    pos = np.flatnonzero(sdf >= 0)
    if len(neg) == 0 and len(pos) == 0:
        raise ValueError("no samples to draw from")
    n_neg = n // 2 if len(pos) else n
    n_neg = n_neg if len(neg) else 0
    n_pos = n - n_neg

    def draw(idx: np.ndarray, k: int) -> np.ndarray:
        if k == 0:
            return idx[:0]
        return rng.choice(idx, size=k, replace=k > len(idx))

    return np.concatenate([draw(neg, n_neg), draw(pos, n_pos)])


def object_file_name(spec: str) -> str:
    """File name of an object's samples: the spec with unsafe characters replaced."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", spec).strip("_") + ".npz"


def object_seed(seed: int, spec: str) -> np.random.SeedSequence:
    """Per-object seed independent of order and workers."""
    return np.random.SeedSequence(entropy=seed, spawn_key=(zlib.crc32(spec.encode()),))


def save_samples(path: str | os.PathLike, samples: SdfSamples, meta: dict[str, Any]) -> None:
    """Write one object's samples atomically (temp file + rename) as an uncompressed .npz."""
    atomic_write(path, lambda fh: np.savez(
        fh, xyz=samples.xyz, sdf=samples.sdf, group=samples.group,
        meta=np.array(json.dumps(meta))))


def load_samples(path: str | os.PathLike) -> tuple[SdfSamples, dict[str, Any]]:
    """(samples, meta) from a file written by :func:`save_samples`; ValueError naming bad files."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            xyz, sdf, group = data["xyz"], data["sdf"], data["group"]
            meta = json.loads(str(data["meta"]))
    except (OSError, KeyError, ValueError, EOFError, zlib.error, zipfile.BadZipFile) as exc:
        raise ValueError(f"cannot read SDF samples {path}: {exc}") from None
    if xyz.ndim != 2 or xyz.shape[1] != 3 or sdf.shape != (len(xyz),) or group.shape != sdf.shape:
        raise ValueError(f"{path}: inconsistent shapes xyz {xyz.shape} sdf {sdf.shape}")
    return SdfSamples(xyz=xyz.astype(np.float32), sdf=sdf.astype(np.float32), group=group), meta


MESH_ENTRY_KEYS = ("path", "up_axis", "category", "align_yaw")


def mesh_entry_spec(entry: dict, where: str, base_dir: Path | None = None) -> str:
    """Object spec of an object-list entry ``{path, up_axis, category, align_yaw}``.

    ``path`` is a mesh file (relative paths are taken from ``base_dir``, the YAML file's folder);
    ``up_axis`` y|z (default z, REP-103); ``category`` one of the six (default unknown);
    ``align_yaw`` turns it into the category's canonical yaw (default true when a category is
    given). The spec carries them as options: ``/abs/mug.stl@up=y,category=mug,align=yes``.
    """
    unknown = sorted(set(entry) - set(MESH_ENTRY_KEYS))
    if unknown or "path" not in entry or not isinstance(entry["path"], str):
        raise ValueError(f"{where}: a mesh entry needs a string 'path' and only the keys "
                         f"{list(MESH_ENTRY_KEYS)}; got {sorted(entry)}")
    path = Path(entry["path"]).expanduser()
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    up = entry.get("up_axis", "z")
    category = entry.get("category", "unknown")
    align = entry.get("align_yaw", category != "unknown")
    if up not in ("y", "z") or not isinstance(align, bool) or not isinstance(category, str):
        raise ValueError(f"{where}: up_axis must be y or z, align_yaw true or false, category a "
                         f"string; got {entry}")
    options = [f"up={up}", f"category={category}", f"align={'yes' if align else 'no'}"]
    return f"{path.resolve()}@{','.join(options)}"


def objects_from_yaml(data: Any, where: str, base_dir: Path | None = None) -> tuple[str, ...]:
    """Object specs from a YAML ``objects`` entry: a list of specs and/or categories x instances.

    Mapping form: ``{categories: [mug, ...], instances: [start, stop], specs: [...],
    augmentations: N}`` with ``stop`` exclusive; ``specs`` entries are spec strings or mesh
    entries (:func:`mesh_entry_spec`); ``augmentations: N`` adds N augmented copies
    (``@aug=1..N``, touchsdf_objects.augment) of every entry of ``specs``.
    """
    if data is None:
        return ()
    if isinstance(data, list):
        specs_out = []
        for i, item in enumerate(data):
            if isinstance(item, dict):
                specs_out.append(mesh_entry_spec(item, f"{where}[{i}]", base_dir))
            elif isinstance(item, str):
                specs_out.append(item)
            else:
                raise ValueError(f"{where} must be a list of spec strings or mesh entries")
        return tuple(specs_out)
    if not isinstance(data, dict):
        raise ValueError(f"{where} must be a list of specs or a mapping")
    unknown = sorted(set(data) - {"categories", "instances", "specs", "augmentations"})
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}")
    specs: list[str] = []
    cats = data.get("categories") or []
    if cats:
        inst = data.get("instances")
        if (
            not isinstance(inst, list)
            or len(inst) != 2
            or not all(isinstance(i, int) for i in inst)
            or not 0 <= inst[0] < inst[1]
        ):
            raise ValueError(f"{where}.instances must be [start, stop) with 0 <= start < stop")
        specs += [f"{c}:{i}" for c in cats for i in range(inst[0], inst[1])]
    explicit = list(objects_from_yaml(data.get("specs"), f"{where}.specs", base_dir))
    copies = data.get("augmentations", 0)
    if isinstance(copies, bool) or not isinstance(copies, int) or copies < 0:
        raise ValueError(f"{where}.augmentations must be an integer >= 0, got {copies!r}")
    specs += explicit
    for n in range(1, copies + 1):
        specs += [_augmentation_spec(s, n) for s in explicit]
    return tuple(specs)


def _augmentation_spec(spec: str, number: int) -> str:
    """``spec`` with ``@aug=number`` among its options, in the canonical option order."""
    from touchsdf_objects.objects import join_spec, split_spec

    base, options = split_spec(spec)
    return join_spec(base, dataclasses.replace(options, aug=number))


def load_data_spec(path: str | os.PathLike) -> DataSpec:
    """DataSpec from a YAML file (``seed``, ``objects``, ``sampling``)."""
    raw = load_yaml(path)
    unknown = sorted(set(raw) - {"seed", "objects", "sampling"})
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {unknown}; allowed: objects, sampling, seed")
    seed = raw.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise ValueError(f"{path}: seed must be an integer")
    objects = objects_from_yaml(raw.get("objects"), f"{path}:objects", Path(path).parent)
    sampling = dataclass_from_dict(SamplingConfig, raw.get("sampling"), f"{path}:sampling")
    return DataSpec(seed=seed, objects=objects, sampling=sampling)


def _make_one(args: tuple[str, str, int, SamplingConfig]) -> tuple[str, str, float]:
    """Worker: load, sample and write one object. Returns (spec, status, seconds)."""
    spec, out_dir, seed, sampling = args
    path = Path(out_dir) / object_file_name(spec)
    if path.exists():
        return spec, "skipped", 0.0
    t0 = time.perf_counter()
    from touchsdf_objects.objects import load_object

    obj = load_object(spec, max_faces=sampling.max_faces)
    samples = sample_sdf(obj.vertices, obj.faces, sampling, object_seed(seed, spec))
    meta = {
        "spec": spec,
        "object_id": str(obj.object_id),
        "category": str(obj.category),
        "seed": seed,
        "sampling": dataclass_to_dict(sampling),
        "num_vertices": int(len(obj.vertices)),
        "num_faces": int(len(obj.faces)),
    }
    save_samples(path, samples, meta)
    return spec, "written", time.perf_counter() - t0


def make_dataset(spec: DataSpec, out_dir: str | os.PathLike, workers: int = 1) -> dict[str, Any]:
    """Write every object's samples (skipping finished ones) and the ``dataset.json`` manifest."""
    from tqdm import tqdm

    if not spec.objects:
        raise ValueError("no objects to sample")
    if len(set(spec.objects)) != len(spec.objects):
        raise ValueError("object list has duplicates")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    jobs = [(s, str(out_dir), spec.seed, spec.sampling) for s in spec.objects]
    counts = {"written": 0, "skipped": 0}
    bar = tqdm(total=len(jobs), desc="sdf samples", unit="obj")
    if workers <= 1:
        results = map(_make_one, jobs)
        for name, status, _ in results:
            counts[status] += 1
            bar.set_postfix_str(name)
            bar.update()
    else:
        with ProcessPoolExecutor(max_workers=workers, initializer=pool_worker_signals) as pool:
            for name, status, _ in pool.map(_make_one, jobs):
                counts[status] += 1
                bar.set_postfix_str(name)
                bar.update()
    bar.close()
    manifest = write_manifest(out_dir, spec)
    return {**counts, "manifest": str(manifest)}


def write_manifest(out_dir: str | os.PathLike, spec: DataSpec) -> Path:
    """``dataset.json``: seed, sampling config and the object list (what training reads)."""
    manifest = {
        "seed": spec.seed,
        "sampling": dataclass_to_dict(spec.sampling),
        "objects": [{"spec": s, "file": object_file_name(s)} for s in spec.objects],
    }
    path = Path(out_dir) / MANIFEST_FILE
    atomic_write_text(path, json.dumps(manifest, indent=1) + "\n")
    return path


@interruptible("make_sdf_dataset", "objects written so far are kept: rerun to resume")
def main(argv: list[str] | None = None) -> int:
    """CLI: ``make_sdf_dataset --objects SPEC.yaml|mug:1 bowl:2 ... --output DIR``."""
    parser = argparse.ArgumentParser(
        prog="make_sdf_dataset", description="Write DeepSDF SDF samples, one .npz per object."
    )
    parser.add_argument(
        "--objects", nargs="+", required=True,
        help="a data spec YAML file (seed, objects, sampling) or a list of object specs",
    )
    parser.add_argument("--output", required=True, help="output folder (resumable)")
    parser.add_argument("--seed", type=int, default=None, help="overrides the spec file's seed")
    parser.add_argument("--workers", type=int, default=1, help="worker processes")
    args = parser.parse_args(argv)
    try:
        if len(args.objects) == 1 and args.objects[0].endswith((".yaml", ".yml")):
            spec = load_data_spec(args.objects[0])
        else:
            spec = DataSpec(objects=tuple(args.objects))
        if args.seed is not None:
            spec = DataSpec(seed=args.seed, objects=spec.objects, sampling=spec.sampling)
        if args.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {args.workers}")
        result = make_dataset(spec, args.output, workers=args.workers)
    except (ValueError, ImportError, OSError) as exc:
        print(f"make_sdf_dataset: error: {exc}", file=sys.stderr)
        return 1
    print(
        f"make_sdf_dataset: {result['written']} written, {result['skipped']} skipped, "
        f"manifest {result['manifest']}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
