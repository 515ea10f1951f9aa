"""The recon session on disk, so that a recon node killed mid-session loses no touch.

A session is one ObjectInfo (object id, placement, and the header stamp of the message that
announced it, so a new run on the same object is a new session) plus every accepted patch in the
normalised object frame, exactly as the Reconstructor holds it. Layout of the store directory:

    session.json            the session key (written first, atomically)
    patches/00000012.npz    one file per accepted touch (points, normals, sdf), written atomically

Opening the store with the key of the session it holds returns its patches (a restarted node
carries on); any other key discards them and starts afresh. Files are written to a temporary name
and renamed, so a kill mid-write leaves either the old state or the new, never a half patch; an
unreadable patch file is reported and skipped, not fatal.
"""

from __future__ import annotations

import json
import os
import shutil
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from touchsdf_common.files import atomic_write

from touchsdf_recon.reconstructor import Patch

KEY_FILE = "session.json"
PATCH_DIR = "patches"
FORMAT = "touchsdf_recon.session/1"


@dataclass(frozen=True)
class SessionKey:
    """What identifies a session: the object, its placement and the announcing message's stamp."""

    object_id: str
    pose: tuple[float, ...]  # 4x4 normalised -> world, row-major
    scale: float  # metres per normalised unit
    stamp_ns: int  # header stamp of the ObjectInfo that started the session

    @staticmethod
    def of(object_id: str, pose: np.ndarray, scale: float, stamp_ns: int) -> SessionKey:
        return SessionKey(object_id, tuple(float(v) for v in np.asarray(pose).reshape(16)),
                          float(scale), int(stamp_ns))

    def matches(self, other: SessionKey) -> bool:
        return (self.object_id == other.object_id and self.stamp_ns == other.stamp_ns
                and np.allclose(self.pose, other.pose, atol=1e-9)
                and abs(self.scale - other.scale) <= 1e-12 * max(1.0, abs(self.scale)))


class SessionStore:
    """Append-only store of one session's patches in a directory (see the module docstring)."""

    def __init__(self, directory: str | os.PathLike) -> None:
        self.directory = Path(directory)
        self.key: SessionKey | None = None

    @property
    def patch_dir(self) -> Path:
        return self.directory / PATCH_DIR

    def stored_key(self) -> SessionKey | None:
        """The key on disk, None when there is none or it is unreadable."""
        try:
            raw = json.loads((self.directory / KEY_FILE).read_text())
            if raw.get("format") != FORMAT:
                return None
            return SessionKey(str(raw["object_id"]), tuple(float(v) for v in raw["pose"]),
                              float(raw["scale"]), int(raw["stamp_ns"]))
        except (OSError, ValueError, KeyError, TypeError):
            return None

    def open(self, key: SessionKey) -> tuple[list[Patch], list[str]]:
        """Start or resume the session `key`: (stored patches by touch id, problems met).

        Patches come back only when the store holds this very session; otherwise it is cleared.
        """
        stored = self.stored_key()
        self.key = key
        if stored is not None and stored.matches(key):
            return self._read_patches()
        self.clear()
        self.directory.mkdir(parents=True, exist_ok=True)
        self.patch_dir.mkdir(exist_ok=True)
        record = {"format": FORMAT, "object_id": key.object_id, "pose": list(key.pose),
                  "scale": key.scale, "stamp_ns": key.stamp_ns}
        atomic_write(self.directory / KEY_FILE, lambda fh: fh.write(
            (json.dumps(record, indent=1) + "\n").encode()))
        return [], []

    def append(self, patch: Patch) -> None:
        """Persist one accepted patch (OSError when the disk refuses)."""
        if self.key is None:
            raise RuntimeError("SessionStore.append before open")
        path = self.patch_dir / f"{int(patch.touch_id):08d}.npz"
        atomic_write(path, lambda fh: np.savez(
            fh, touch_id=np.int64(patch.touch_id), points=patch.points.astype(np.float64),
            normals=patch.normals.astype(np.float64), sdf=patch.sdf.astype(np.float64),
            free_points=patch.free_points.astype(np.float64),
            free_bounds=patch.free_bounds.astype(np.float64)))

    def clear(self) -> int:
        """Delete the stored session; returns how many patches it held."""
        held = len(list(self.patch_dir.glob("*.npz"))) if self.patch_dir.is_dir() else 0
        if self.directory.is_dir():
            (self.directory / KEY_FILE).unlink(missing_ok=True)
            shutil.rmtree(self.patch_dir, ignore_errors=True)
        return held

    def _read_patches(self) -> tuple[list[Patch], list[str]]:
        patches, problems = [], []
        for path in sorted(self.patch_dir.glob("*.npz")):
            try:
                with np.load(path, allow_pickle=False) as data:
                    free = (data["free_points"], data["free_bounds"]) if (
                        "free_points" in data.files) else (np.zeros((0, 3)), np.zeros(0))
                    patch = Patch(int(data["touch_id"]), data["points"], data["normals"],
                                  data["sdf"], *free)  # patches stored before: no free space
                n, f = len(patch.points), len(patch.free_points)
                if patch.points.shape != (n, 3) or patch.normals.shape != (n, 3) \
                        or patch.sdf.shape != (n,) or n == 0 \
                        or patch.free_points.shape != (f, 3) or patch.free_bounds.shape != (f,):
                    raise ValueError("arrays of inconsistent shapes")
                if not (np.isfinite(patch.points).all() and np.isfinite(patch.normals).all()
                        and np.isfinite(patch.sdf).all() and np.isfinite(patch.free_points).all()
                        and np.isfinite(patch.free_bounds).all()):
                    raise ValueError("non-finite values")
                patches.append(patch)
            except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as err:
                problems.append(f"{path}: {err}")
        return patches, problems
