"""Driver bridge core (no rclpy): sensor_msgs-style images + stamped poses -> touches.

A real tactile driver streams images (25-60 Hz) and the arm's pose comes separately. The bridge
turns that stream into the contract's TactileContact, one per touch:

* ``image_to_penetration``: 32FC1 metres, 16UC1 millimetres, mono8/rgb8 through a linear
  intensity-to-depth map -> float32 penetration metres (NaN/inf pixels read as no
  penetration, negative values clipped at 0);
* ``fit_to_model``: crop (a configured box, else the centred square) and resize by area
  interpolation to the model's square image;
* ``PoseBuffer``: the recent sensor poses, looked up by image stamp within a tolerance;
* ``ContactEpisodes``: consecutive in-contact frames form one touch; by default the frame with
  the largest contact area is emitted when the contact ends (or after a timeout, or when the
  sensor has travelled away from where the contact began), so a stream pressed for a second
  gives one touch, not thirty, and a lost release frame on a best-effort link does not merge
  two touches;
* ``Preprocess``: the pluggable step between conversion and contact detection (identity by
  default) where a real-to-sim image translation model goes.

Contact is decided on a 2x-decimated copy of the map with contact_segmentation (robust to
per-pixel noise), so that the bridge stays within its 2 ms budget per 256x256 image.
"""

from __future__ import annotations

import functools
import importlib
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from touchsdf_perception.contact_segmentation import SegmentationConfig, contact_mask

ENCODINGS = ("32FC1", "16UC1", "mono8", "rgb8", "bgr8", "mono16")
EMIT_MODES = ("peak", "every")


@dataclass(frozen=True)
class BridgeConfig:
    """What the bridge needs to know about the driver (node parameters of the same names)."""

    image_size_px: int = 256  # the model's square image
    crop_px: tuple[int, ...] = ()  # (x, y, width, height) of the sensor's disc; (): centre square
    depth_scale_16uc1_m: float = 0.001  # metres per 16UC1 count (depth drivers: millimetres)
    intensity_to_depth_m: float = 0.005 / 255.0  # metres per 8-bit intensity (mono8/rgb8)
    intensity_offset: float = 0.0  # intensity of the undeformed skin, subtracted first
    pose_tolerance_s: float = 0.02  # image and pose stamps must be this close, seconds
    pose_history_s: float = 2.0  # poses kept for matching, seconds
    contact_min_area_px: int = 200  # contact pixels (model resolution) that make a contact
    noise_std_m: float = -1.0  # per-pixel noise std, metres; < 0: estimate from each image
    emit: str = "peak"  # peak: one touch per contact episode; every: each in-contact frame
    episode_timeout_s: float = 0.5  # peak: emit when no frame came for this long
    episode_max_travel_m: float = 0.01  # peak: a contact this far from the episode's first
    # frame (sensor origin, metres) is a new touch: the arm moved, the release frame was lost
    max_penetration_m: float = 0.02  # deeper readings are rejected (the skin radius)

    def __post_init__(self) -> None:
        if self.image_size_px < 2:
            raise ValueError(f"image_size_px must be >= 2, got {self.image_size_px}")
        if self.crop_px and (len(self.crop_px) != 4 or min(self.crop_px[2:]) < 1
                             or min(self.crop_px[:2]) < 0):
            raise ValueError(f"crop_px must be empty or x, y, width, height (width, height >= 1,"
                             f" x, y >= 0), got {list(self.crop_px)}")
        for name in ("depth_scale_16uc1_m", "intensity_to_depth_m", "pose_tolerance_s",
                     "pose_history_s", "episode_timeout_s", "episode_max_travel_m",
                     "max_penetration_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not math.isfinite(self.intensity_offset):
            raise ValueError(f"intensity_offset must be finite, got {self.intensity_offset!r}")
        if self.contact_min_area_px < 1:
            raise ValueError(f"contact_min_area_px must be >= 1, got {self.contact_min_area_px}")
        if self.emit not in EMIT_MODES:
            raise ValueError(f"emit must be one of {EMIT_MODES}, got {self.emit!r}")


def image_to_penetration(data: np.ndarray, encoding: str, config: BridgeConfig
                         ) -> np.ndarray:
    """Decoded image array (H, W) or (H, W, 3) -> (H, W) float32 penetration metres.

    ValueError for an unknown encoding, a wrong shape or a reading deeper than
    ``max_penetration_m``."""
    if encoding not in ENCODINGS:
        raise ValueError(f"unknown encoding {encoding!r}; known: {', '.join(ENCODINGS)}")
    arr = np.asarray(data)
    if encoding in ("rgb8", "bgr8"):
        if arr.ndim != 3 or arr.shape[2] != 3:
            raise ValueError(f"{encoding} image must be (H, W, 3), got {arr.shape}")
        arr = arr.astype(np.float32).mean(axis=2)  # luminance as the mean of the channels
    elif arr.ndim != 2:
        raise ValueError(f"{encoding} image must be (H, W), got {arr.shape}")
    if encoding == "32FC1":
        depth = arr.astype(np.float32, copy=False)
    elif encoding == "16UC1":
        depth = arr.astype(np.float32) * np.float32(config.depth_scale_16uc1_m)
    else:  # mono8, mono16, rgb8, bgr8: linear intensity -> depth map
        depth = (arr.astype(np.float32) - np.float32(config.intensity_offset)) * np.float32(
            config.intensity_to_depth_m)
    if min(depth.shape) < 2:
        raise ValueError(f"image is {depth.shape[0]}x{depth.shape[1]}, too small")
    depth = np.where(np.isfinite(depth), depth, np.float32(0.0))
    depth = np.maximum(depth, np.float32(0.0))
    deepest = float(depth.max())
    if deepest > config.max_penetration_m:
        raise ValueError(f"penetration {deepest:.3g} m exceeds {config.max_penetration_m} m "
                         "(wrong encoding or scale?)")
    return depth


def fit_to_model(penetration: np.ndarray, config: BridgeConfig) -> np.ndarray:
    """Crop to the sensor's square and resize by area averaging to image_size_px square."""
    h, w = penetration.shape
    if config.crop_px:
        x, y, cw, ch = config.crop_px
        if x + cw > w or y + ch > h:
            raise ValueError(f"crop {list(config.crop_px)} does not fit a {w}x{h} image")
        if cw != ch:
            raise ValueError(f"crop must be square, got {cw}x{ch}")
        penetration = penetration[y:y + ch, x:x + cw]
    elif h != w:
        side = min(h, w)
        top, left = (h - side) // 2, (w - side) // 2
        penetration = penetration[top:top + side, left:left + side]
    size = config.image_size_px
    side = penetration.shape[0]
    if side == size:
        return np.ascontiguousarray(penetration, dtype=np.float32)
    weights = area_weights(side, size)  # rows and columns alike: two small matrix products
    return (weights @ penetration.astype(np.float32) @ weights.T).astype(np.float32)


@functools.lru_cache(maxsize=8)
def area_weights(side: int, size: int) -> np.ndarray:
    """(size, side) resampling matrix of area interpolation: output pixel i averages the input
    span [i, i + 1) * side / size, each input pixel weighted by its overlap (block means for an
    integer factor, exact linear shares when enlarging)."""
    edges = np.arange(size + 1) * (side / size)
    starts, ends = edges[:-1, None], edges[1:, None]
    pixels = np.arange(side)[None, :]
    overlap = np.clip(np.minimum(ends, pixels + 1) - np.maximum(starts, pixels), 0, None)
    return (overlap / overlap.sum(axis=1, keepdims=True)).astype(np.float32)


def contact_area_px(penetration: np.ndarray, config: BridgeConfig) -> int:
    """Contact pixels of a model-size map, counted on its 2x-decimated copy (times 4)."""
    small = penetration[::2, ::2]
    seg = SegmentationConfig(noise_std_m=config.noise_std_m, smoothing_px=1.0, min_area_px=8)
    mask, _ = contact_mask(small, seg)
    return 4 * int(mask.sum())


def stamp_seconds(stamp) -> float:
    """A builtin_interfaces/Time (``sec``, ``nanosec``) as float seconds, the unit stamps are
    matched and episodes timed in."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


class PoseBuffer:
    """Recent stamped poses (seconds, 4x4 world <- sensor) matched to image stamps."""

    def __init__(self, history_s: float) -> None:
        self.history_s = history_s
        self._poses: deque[tuple[float, np.ndarray, str]] = deque()

    def add(self, stamp_s: float, pose: np.ndarray, frame_id: str) -> None:
        """Append a pose; ValueError when its stamp is older than the newest one."""
        if self._poses and stamp_s < self._poses[-1][0]:
            raise ValueError(f"pose stamp {stamp_s:.3f} s is older than the last one "
                             f"({self._poses[-1][0]:.3f} s)")
        self._poses.append((stamp_s, pose, frame_id))
        while self._poses and self._poses[0][0] < stamp_s - self.history_s:
            self._poses.popleft()

    def newest_stamp(self) -> float | None:
        return self._poses[-1][0] if self._poses else None

    def lookup(self, stamp_s: float, tolerance_s: float) -> tuple[np.ndarray, str] | None:
        """The pose nearest in time to ``stamp_s`` if within ``tolerance_s``, else None."""
        if not self._poses:
            return None
        best = min(self._poses, key=lambda item: abs(item[0] - stamp_s))
        if abs(best[0] - stamp_s) > tolerance_s:
            return None
        return best[1], best[2]


@dataclass
class Frame:
    """One converted image with its matched pose."""

    stamp_s: float
    stamp: object  # the message's builtin_interfaces/Time, passed through
    penetration: np.ndarray  # (N, N) float32 metres, model size
    pose: np.ndarray  # (4, 4) world <- sensor
    frame_id: str
    contact_area_px: int


class ContactEpisodes:
    """Groups consecutive in-contact frames; says which frame becomes the touch.

    An episode ends at the first frame without contact, at a gap of more than ``timeout_s``
    between stamps, or at a contact frame whose sensor origin is more than ``max_travel_m`` from
    the episode's first frame (the arm went on to the next touch and the frames between, sent
    best effort, were lost)."""

    def __init__(self, emit: str, timeout_s: float, max_travel_m: float = math.inf) -> None:
        if emit not in EMIT_MODES:
            raise ValueError(f"emit must be one of {EMIT_MODES}, got {emit!r}")
        if not max_travel_m > 0:
            raise ValueError(f"max_travel_m must be > 0, got {max_travel_m!r}")
        self.emit, self.timeout_s, self.max_travel_m = emit, timeout_s, max_travel_m
        self.best: Frame | None = None
        self.first: Frame | None = None  # the open episode's first frame
        self.last_stamp_s: float | None = None

    def push(self, frame: Frame, in_contact: bool) -> Frame | None:
        """Feed one frame; returns the frame to publish as a touch, if one is complete."""
        if self.emit == "every":
            return frame if in_contact else None
        out = None
        if self.best is not None and (
                (self.last_stamp_s is not None
                 and frame.stamp_s - self.last_stamp_s > self.timeout_s)
                or (in_contact and self._travel_m(frame) > self.max_travel_m)):
            out = self.take()  # a gap in the stream, or a contact elsewhere, ends the episode
        self.last_stamp_s = frame.stamp_s
        if in_contact:
            if self.best is None:
                self.first = frame
            if self.best is None or frame.contact_area_px > self.best.contact_area_px:
                self.best = frame
            return out
        if self.best is not None:
            out = self.take()
        return out

    def _travel_m(self, frame: Frame) -> float:
        """Distance of ``frame``'s sensor origin from the open episode's first frame, metres."""
        return float(np.linalg.norm(frame.pose[:3, 3] - self.first.pose[:3, 3]))

    def take(self) -> Frame | None:
        """End the open episode now (the stream stopped): its best frame, or None."""
        out, self.best, self.first = self.best, None, None
        return out


Preprocess = Callable[[np.ndarray], np.ndarray]


def identity(penetration: np.ndarray) -> np.ndarray:
    """The default preprocessing step: the map as it is."""
    return penetration


def load_preprocess(spec: str) -> Preprocess:
    """``module:function`` -> the callable (empty: identity). The function takes and returns an
    (N, N) float32 penetration map in metres; a real-to-sim image model goes here."""
    if not spec:
        return identity
    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name or not attr:
        raise ValueError(f"preprocess must be 'module:function', got {spec!r}")
    try:
        func = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"cannot load preprocess {spec!r}: {exc}") from None
    if not callable(func):
        raise ValueError(f"preprocess {spec!r} is not callable")
    return func


def run_preprocess(func: Preprocess, penetration: np.ndarray) -> np.ndarray:
    """Apply the hook and check it kept the contract (same shape, finite, >= 0 metres)."""
    out = np.asarray(func(penetration), dtype=np.float32)
    if out.shape != penetration.shape:
        raise ValueError(f"preprocess returned shape {out.shape}, expected {penetration.shape}")
    if not np.isfinite(out).all() or (out.size and out.min() < 0):
        raise ValueError("preprocess returned NaN/inf or negative penetration")
    return out
