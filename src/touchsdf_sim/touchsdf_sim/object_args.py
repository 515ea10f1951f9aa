"""The object options every CLI that takes ``--object``/``--objects`` shares: ``--up-axis``, ``--size``.

One place, so reconstruct_object, evaluate, bringup, load_test and collect_touch_dataset mean the
same thing by them: ``--up-axis y|z`` is the mesh files' up axis (default: the source's own, Z for
files, REP-103); ``--size`` the placed bounding-box diagonal in metres, or ``native`` for the
mesh's own size (its units as metres).
"""

from __future__ import annotations

import argparse
import math

from touchsdf_objects.objects import with_up_axis

__all__ = ["add_object_options", "object_spec", "parse_size"]


def parse_size(text: str | None) -> float | str | None:
    """``--size`` value: None (the default 0.2 m), metres in 0.01-2.0, or "native"."""
    from .session import SCALE_RANGE_M

    if text is None or text == "":
        return None
    if text == "native":
        return "native"
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"--size must be metres or 'native', got {text!r}") from None
    low, high = SCALE_RANGE_M
    if not (math.isfinite(value) and low <= value <= high):
        raise ValueError(f"--size {text} is outside {low}-{high} m")
    return value


def add_object_options(parser: argparse.ArgumentParser, size: bool = True) -> None:
    parser.add_argument("--up-axis", choices=("y", "z"), default=None,
                        help="up axis of mesh files (default: the source's own; files are Z up, "
                        "REP-103; ShapeNet and glTF are Y up)")
    if size:
        parser.add_argument("--size", default=None, metavar="METRES|native",
                            help="placed size: bounding-box diagonal in metres (default 0.2, as "
                            "the paper), or 'native' for the mesh's own size in metres")


def object_spec(spec: str, args: argparse.Namespace) -> str:
    """``spec`` with the parsed ``--up-axis`` applied (ValueError on a conflicting @up=)."""
    return with_up_axis(spec, getattr(args, "up_axis", None))


def up_axis_parameter(value) -> str:
    """sim_node's `up_axis` parameter: '', 'y' or 'z' (YAML 1.1 reads a bare y as true)."""
    if value is True:
        return "y"
    if value not in ("", "y", "z"):
        raise ValueError(f"parameter up_axis must be '', 'y' or 'z', got {value!r}")
    return value
