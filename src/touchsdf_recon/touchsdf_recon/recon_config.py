"""The reconstruction core's configuration (config/recon.yaml): patch sampling, the support
prior, the fit's starts, placement, active touch and meshing, loaded with the shipped values as
defaults so a partial YAML (config/ablations/) names only what it changes."""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path

from touchsdf_common.config import package_file
from touchsdf_recon.active_touch import ActiveTouchConfig
from touchsdf_recon.config_io import dataclass_from_dict, dataclass_to_dict, load_yaml
from touchsdf_recon.latent_fit import FitConfig
from touchsdf_recon.meshing import MeshingConfig
from touchsdf_recon.placement import PlacementConfig
from touchsdf_recon.sensor_free_space import SensorFreeSpace
from touchsdf_recon.start_selection import StartSelection

MODEL_NAME = "deepsdf_cpu"


def package_path(*parts: str) -> Path:
    """A file shipped with touchsdf_recon (touchsdf_common.config.package_file)."""
    return package_file("touchsdf_recon", *parts)


@dataclass(frozen=True)
class PatchSampling:
    """How patch points become SDF fit samples (normalised frame units)."""

    offsets: tuple[float, ...] = (0.01, -0.01)  # extra samples at p + eps*n with target SDF eps
    max_points_per_patch: int = 500  # surface points kept per touch (random subset beyond)
    max_outside_fraction: float = 0.05  # reject a patch with more points outside the box
    box_half_extent: float = 1.0  # the normalised SDF domain is [-1, 1]^3
    seed: int = 0


@dataclass(frozen=True)
class SupportPrior:
    """Free space that the placement implies, as lower-bound samples of the fit (world metres
    for the table, normalised units for the rest).

    An object stands on the table, so nothing of it lies below the table plane; and with a known
    placement the normalised frame is its bounding box centred, so nothing lies above the mirror
    of the table plane through the box centre either. Touches from above never reach an object's
    bottom, and without these samples a fit is free to extend a squat scan below the table.
    Off by default: measured on the real test split with the procedural prior it did not help
    (mean F@1% at 20 touches 0.58 without, 0.55 with; bowls gain, mugs lose: docs/results.md).
    """

    table: bool = False  # free space below the table plane world z = table_z_m
    table_z_m: float = 0.0
    mirrored_top: bool = False  # free space above the table plane mirrored through the box centre
    samples: int = 2000  # lower-bound samples in all (split over the slabs used)
    band: float = 0.2  # slab thickness beyond each plane (normalised units; the clamp is 0.1)
    seed: int = 0

    def __post_init__(self) -> None:
        if self.samples < 0 or not self.band > 0:
            raise ValueError("support samples must be >= 0 and band > 0")


@dataclass(frozen=True)
class ReconConfig:
    """Everything the reconstruction core needs besides the model (config/recon.yaml)."""

    model_dir: str = ""  # empty: the shipped models/deepsdf_cpu
    # Test-time fit recipe: the model's own (card.json "latent_fit", from its experiment spec),
    # with these keys overriding it (config/recon.yaml `latent_fit:`; usually empty).
    fit_overrides: dict = field(default_factory=dict)
    patches: PatchSampling = field(default_factory=PatchSampling)
    support: SupportPrior = field(default_factory=SupportPrior)
    # free space where the sensor stood at each touch (LocalSurface.sensor_pose)
    sensor_free_space: SensorFreeSpace = field(default_factory=SensorFreeSpace)
    # At every cold start, starts beyond the mean code: the training codes that best explain the
    # samples, each fitted with the warm recipe in the same batch; the lowest final loss wins
    # (0 = off). Shipped 3: docs/results.md, "Real objects".
    training_code_starts: int = 3
    # A warm-started chain can stay in a shape mode the touches have left behind (a bottle
    # without its neck after the neck was touched). With cold_restarts, whenever the touch count
    # has doubled since the last cold start (1, 2, 4, 8, ...), a fit from the mean code runs
    # beside the warm one and the lower loss wins. Known placement only; shipped on.
    cold_restarts: bool = True
    # how the fits of a cold start are compared: fit loss, or touches held out
    start_selection: StartSelection = field(default_factory=StartSelection)
    # known: the told placement (ObjectInfo) is the truth; estimate: fitted with the shape
    placement: PlacementConfig = field(default_factory=PlacementConfig)
    # where to touch next (issue #14): candidate touches scored by the shape's uncertainty
    active_touch: ActiveTouchConfig = field(default_factory=ActiveTouchConfig)
    live_meshing: MeshingConfig = field(
        default_factory=lambda: MeshingConfig(resolution=128, coarse_resolution=16))
    final_meshing: MeshingConfig = field(  # the largest piece: free space can leave blobs
        default_factory=lambda: MeshingConfig(keep_largest_component=True))
    num_threads: int = 2
    sensor_config: str = ""  # sensor geometry YAML for active touch; empty: the shared tactip.yaml

    @staticmethod
    def from_yaml(path: str | os.PathLike | None = None) -> ReconConfig:
        path = package_path("config", "recon.yaml") if path is None else Path(path)
        data = dict(load_yaml(path))
        where = str(path)
        overrides = data.pop("latent_fit", {}) or {}
        dataclass_from_dict(FitConfig, overrides, f"{where}:latent_fit")  # unknown keys -> error
        sections = {
            "patches": (PatchSampling, data.pop("patches", {})),
            "support": (SupportPrior, data.pop("support", {})),
            "sensor_free_space": (SensorFreeSpace, data.pop("sensor_free_space", {})),
            "placement": (PlacementConfig, data.pop("placement", {})),
            "start_selection": (StartSelection, data.pop("start_selection", {})),
            "active_touch": (ActiveTouchConfig, data.pop("active_touch", {})),
            "live_meshing": (MeshingConfig, data.pop("live_meshing", {})),
            "final_meshing": (MeshingConfig, data.pop("final_meshing", {})),
        }
        base = dataclass_from_dict(ReconConfig, data, where)
        # a section's missing keys keep ReconConfig's values (= the shipped recon.yaml), so a
        # partial file (config/ablations/) is the shipped settings plus what it names
        return dataclasses.replace(base, fit_overrides=dict(overrides), **{
            name: dataclass_from_dict(cls, {**dataclass_to_dict(getattr(base, name)),
                                            **(values or {})}, f"{where}:{name}")
            for name, (cls, values) in sections.items()})

    def resolved_model_dir(self) -> Path:
        return Path(self.model_dir) if self.model_dir else package_path("models", MODEL_NAME)
