#!/usr/bin/env python3
"""Offline variants of the placement search on fixed touches (docs/results.md, "Placement from
touch": the draws and the variants tried).

The placement table runs `evaluate` end to end; trying a search variant that way re-simulates
every touch. Here the touches are simulated once per object and draw, and every variant fits the
same ones (identical to evaluate's: same seed, same touches, same told placement).

    python tools/placement_search_dev.py collect --seed 1             # touches of the 22 objects
    python tools/placement_search_dev.py collect --seed 1 --objects pybullet:mug  # one again
    python tools/placement_search_dev.py fit known --seed 1 --placement '{"mode": "known"}'
    python tools/placement_search_dev.py fit shipped --seed 1
    python tools/placement_search_dev.py fit mean_code --seed 1 \\
        --placement '{"code_starts": "mean", "offset_steps": 1, "polish_iterations": 0}'
    python tools/placement_search_dev.py fit truth --seed 0 --from-truth \\
        --placement '{"yaw_known": true, "scale_hypotheses": [1.0], "polish_iterations": 0}'
    python tools/placement_search_dev.py fit chain_5_10 --seed 0 --checkpoints 5 10  # 5, 10, 20
    python tools/placement_search_dev.py compare mean_code shipped     # over every draw fitted
    python tools/placement_search_dev.py compare shipped --known known_fp32  # vs a reference
    python tools/placement_search_dev.py fit known_thin --seed 0 --placement '{"mode": "known"}' \\
        --patches '{"offsets": [0.01, -0.0025]}'                    # recon.yaml patches: too
    python tools/placement_search_dev.py fit known_mirror --seed 0 --mirror \\
        --placement '{"mode": "known"}'            # + mirror images of the patches (symmetry)
    python tools/placement_search_dev.py targets --seed 0    # fit samples' targets vs the truth
    python tools/placement_search_dev.py section ycb:024_bowl --seed 0 --output bowl.png \\
        --patches '{}' '{"offsets": [0.01, -0.0025]}'       # cross-sections of known fits
    python tools/placement_search_dev.py basin guitar:1001 mug:1001 --seed 0  # how far off a
                                              # start may be (the truth moved along one axis)
    python tools/placement_search_dev.py rungs guitar:1001 --seed 0  # each start at each rung

Files go to runs/placement_search_dev/ (gitignored). Seed 0's known-placement reference is
docs/results/placement_known.csv; other seeds need `fit known` first.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import pickle
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "runs" / "placement_search_dev"
OBJECTS = [f"{c}:{i}" for c in ("bowl", "bottle", "camera", "jar", "guitar", "mug")
           for i in (1000, 1001)] + [
    "ycb:025_mug", "ycb:024_bowl", "ycb:006_mustard_bottle", "objsim:waterbottle",
    "ycb:005_tomato_soup_can", "ycb:065-d_cups", "ycb:065-h_cups", "objsim:wineglass",
    "genesis:camera", "pybullet:mug"]  # the placement table's: 12 unseen + the real test split


def _touches_path(spec: str, error: str, seed: int) -> Path:
    return OUT / "touches" / f"{spec.replace(':', '_')}_{error.replace(',', '_')}_s{seed}.pkl"


def _collect_one(job: tuple[str, str, int]) -> str:
    import torch

    torch.set_num_threads(1)
    from touchsdf_objects.objects import load_object
    from touchsdf_perception.contact_segmentation import SegmentationConfig
    from touchsdf_perception.predictor import PatchPredictor
    from touchsdf_perception.touch_cnn import shipped_model_dir
    from touchsdf_sim.session import SimSession

    spec, error, seed = job
    session = SimSession(spec, seed=seed, arm="xarm6", accessible_only=True)
    predictor = PatchPredictor("cnn", str(shipped_model_dir()),
                               segmentation=SegmentationConfig(enabled=True))
    truth_pose, truth_scale = session.placement.pose, session.placement.scale
    patches, attempts = [], 0
    while len(patches) < 20 and attempts < 200:  # evaluate's loop, random touches
        attempts += 1
        contact = session.touch()
        if not contact.ok:
            continue
        patch = predictor.predict(contact.penetration_map[None], contact.sensor_pose[None])[0]
        if len(patch):
            patches.append((contact.touch_id, patch.points_world, patch.normals_world,
                            patch.sdf_offsets, contact.sensor_pose))
    session.close()
    truth = load_object(spec)
    path = _touches_path(spec, error, seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as fh:
        pickle.dump({"spec": spec, "truth_pose": truth_pose, "truth_scale": truth_scale,
                     "patches": patches,
                     "vertices": truth.vertices, "faces": truth.faces}, fh)
    return f"{spec}: {len(patches)} touches"


def _tuples(overrides: dict) -> dict:
    """JSON lists -> tuples (the config dataclasses' sequences)."""
    return {k: tuple(v) if isinstance(v, list) else v for k, v in overrides.items()}


def _recon_config(placement: dict | None = None, patches: dict | None = None,
                  free_space: dict | None = None):
    """recon.yaml with placement:, patches: and sensor_free_space: overrides, one thread per
    fit."""
    from touchsdf_recon.reconstructor import ReconConfig

    config = ReconConfig.from_yaml()
    return dataclasses.replace(
        config, num_threads=1,
        placement=dataclasses.replace(config.placement, **_tuples(placement or {})),
        patches=dataclasses.replace(config.patches, **_tuples(patches or {})),
        sensor_free_space=dataclasses.replace(config.sensor_free_space, **(free_space or {})))


def _add_touches(recon, entries) -> None:
    """Every collected touch into ``recon``: (touch_id, points, normals, sdf offsets[, sensor
    pose]); files collected before the sensor pose was kept have none (no free space)."""
    for touch_id, points, normals, offsets, *pose in entries:
        recon.add_patch(touch_id, points, normals, offsets, pose[0] if pose else None)


# Mirror planes (the axis each one flips) of the categories' canonical frames (+Y up;
# canonical.py: mug handles along +X, so mugs are symmetric in z; bottles, jars and bowls in x
# and z about the box centre). Cameras are left out: their lenses need not be centred.
MIRROR_AXES = {"mug": (2,), "bottle": (0, 2), "jar": (0, 2), "bowl": (0, 2)}


def _mirror_copies(recon, patch, category: str) -> None:
    """Add the mirror images of one stored patch (normalised frame = the true one: known
    placement only) through the category's symmetry planes, as extra touches: a symmetry prior
    for the sides the arm does not reach (session 17 experiment, not in recon)."""
    from touchsdf_recon.reconstructor import Patch

    axes = MIRROR_AXES.get(category, ())
    flips = [(a,) for a in axes] + ([tuple(axes)] if len(axes) == 2 else [])
    for k, flip in enumerate(flips, start=1):
        m = np.ones(3)
        m[list(flip)] = -1.0
        recon.restore_patch(Patch(patch.touch_id + 1_000_000 * k, patch.points * m,
                                  patch.normals * m, patch.sdf.copy()))


def _fit_one(job: tuple[Path, dict, dict, bool, str, int, set[int], bool, dict]) -> dict:
    import torch

    torch.set_num_threads(1)
    from touchsdf_recon.meshing import largest_component, normalised_vertices
    from touchsdf_recon.metrics import mesh_metrics
    from touchsdf_recon.reconstructor import Reconstructor
    from touchsdf_sim.placement_prior import PlacementError, placement_error_of, told_placement

    path, placement, patches, from_truth, error, seed, checkpoints, mirror, free_space = job
    with open(path, "rb") as fh:
        d = pickle.load(fh)
    values = {"mode": "estimate", **placement}
    recon = Reconstructor(_recon_config(values, patches, free_space))
    # the told placement is drawn here, as evaluate draws it (the touches do not depend on it;
    # files collected before it depended on the object carry an outdated one, ignored)
    told = ((d["truth_pose"], d["truth_scale"]) if from_truth or values["mode"] == "known"
            else told_placement(d["truth_pose"], d["truth_scale"], PlacementError.parse(error),
                                seed, d["spec"], 0.0))
    recon.set_object(*told)
    if mirror:
        from touchsdf_objects.objects import spec_category

        category = spec_category(d["spec"])
    t0 = time.perf_counter()
    for count, entry in enumerate(d["patches"], start=1):
        touch_id = entry[0]
        _add_touches(recon, [entry])
        if mirror:
            _mirror_copies(recon, recon.patches[touch_id], category)
        if count in checkpoints and count < len(d["patches"]):  # the chain before the last
            recon.fit()
    fit = recon.fit()
    fit_s = time.perf_counter() - t0  # the whole chain
    mesh = recon.mesh(final=True)
    vertices = normalised_vertices(recon.to_world(mesh.vertices), d["truth_pose"],
                                   d["truth_scale"])
    m = mesh_metrics(vertices, mesh.faces, d["vertices"], d["faces"], 0)
    # the same mesh without its floating blobs (final_meshing keep_largest_component), found
    # once in the object frame
    ov, lf = largest_component(np.asarray(mesh.vertices, dtype=np.float64), mesh.faces)
    lv = normalised_vertices(recon.to_world(ov), d["truth_pose"], d["truth_scale"])
    largest = (mesh_metrics(lv, lf, d["vertices"], d["faces"], 0) if len(lf) < len(mesh.faces)
               else m)
    # the fitted shape's own box in its object frame: training shapes have diagonal 1 and
    # centre 0 there, so a shape larger than that stands for a larger object than sigma says
    box = ov.min(0), ov.max(0)
    # every hypothesis the fit kept, best first: its loss and placement error
    survivors = [{"loss_m": h.loss * told[1],
                  **placement_error_of(*recon.placement(h), d["truth_pose"], d["truth_scale"])}
                 for h in recon.hypotheses]
    return {"object": d["spec"], "cd30k": m["chamfer_distance_30k"], "f1": m["fscore_1pct"],
            "survivors": survivors,
            "shape_diag": float(np.linalg.norm(box[1] - box[0])),
            "shape_centre": ((box[0] + box[1]) / 2).tolist(),
            "cd30k_largest": largest["chamfer_distance_30k"], "f1_largest": largest["fscore_1pct"],
            "fit_s": fit_s, "loss_m": fit.result.loss * told[1],  # told units -> metres
            **placement_error_of(*recon.placement(), d["truth_pose"], d["truth_scale"])}


def _known_recon(d: dict, config):
    """A Reconstructor told the true placement (fits in the true normalised frame), holding all
    of a collected file's patches."""
    from touchsdf_recon.reconstructor import Reconstructor

    recon = Reconstructor(config)
    recon.set_object(d["truth_pose"], d["truth_scale"])
    _add_touches(recon, d["patches"])
    return recon


def targets(seed: int, error: str, patches: dict) -> None:
    """How far the fit samples' target SDFs are from the true SDF at their points (normalised
    units), per kind of sample: the patch points (target 0) and each along-normal offset. An
    inward offset deeper than half a wall lands beyond it, where the true SDF is positive.
    Then the sensors' free space (sensor_free_space: lower bounds): the share of its samples
    whose bound exceeds the true SDF by more than 1 mm and the largest excess (mm at the
    object's scale): a bound above the truth says the sensor stood inside the object."""
    from touchsdf_recon.sdf_data import signed_distance

    config = _recon_config(patches=patches)
    offsets = config.patches.offsets
    print("mean |true SDF - target| of the fit samples (normalised units; 0.01 = 2 mm at 0.2 m);"
          " free space: bounds > true SDF + 1 mm (share, largest excess mm)")
    print("| object | patch points | " + " | ".join(f"offset {e:+g}" for e in offsets)
          + " | free-space bounds | share above the truth | largest excess (mm) |")
    print("|---|---|" + "---|" * (len(offsets) + 3))
    for spec in OBJECTS:
        with open(_touches_path(spec, error, seed), "rb") as fh:
            d = pickle.load(fh)
        recon = _known_recon(d, config)
        points, target = recon.fit_samples()  # patch points first, then one block per offset
        error_abs = np.abs(signed_distance(points.astype(np.float64), d["vertices"], d["faces"])
                           - target)
        n_points = sum(len(p.points) for p in recon.patches.values())
        n_surface = (len(points) - n_points) // max(1, len(offsets))  # offsets of target-0 points
        ends = [n_points + i * n_surface for i in range(len(offsets) + 1)]
        blocks = np.split(error_abs, ends[:-1]) if offsets else [error_abs]
        free = [p for p in recon.patches.values() if len(p.free_points)]
        cells = ["0", "-", "-"]
        if free:
            pts = np.concatenate([p.free_points for p in free])
            bound = np.concatenate([p.free_bounds for p in free])
            excess_m = (bound - signed_distance(pts, d["vertices"], d["faces"])) * d["truth_scale"]
            cells = [str(len(pts)), f"{np.mean(excess_m > 0.001):.2%}",
                     f"{1000 * max(0.0, float(excess_m.max())):.1f}"]
        print(f"| {spec} | " + " | ".join(f"{b.mean():.5f}" for b in blocks) + " | "
              + " | ".join(cells) + " |", flush=True)


BASIN_STARTS = ([("yaw", v) for v in (0, 10, 20, 30, 45, 90, 180)]
                + [("offset_mm", v) for v in (5, 10, 20)]
                + [("size", v) for v in (0.9, 0.95, 1.05, 1.1)])


def basin(spec: str, seed: int, error: str, placement: dict) -> list[dict]:
    """How far off a start of the joint fit may be and still reach the true placement: one fit
    per start (the search's 300 + polish's 120 iterations, its matched code, standing on the
    table), each start the truth moved along one axis (BASIN_STARTS: yaw in deg, an offset
    along the table in mm, a size factor)."""
    import torch

    torch.set_num_threads(1)
    from touchsdf_recon.placement import (
        Hypothesis,
        StartSamples,
        fit_placement,
        matched_codes,
        registered_offsets,
    )
    from touchsdf_sim.placement_prior import placement_error_of

    with open(_touches_path(spec, error, seed), "rb") as fh:
        d = pickle.load(fh)
    recon = _known_recon(d, _recon_config({"mode": "estimate", **placement}))
    cfg = dataclasses.replace(recon.config.placement, offset_steps=1, survivors=1)
    points, sdf, bound = recon.all_samples()
    up = recon.up_normalised()
    samples = StartSamples.pick(points, sdf, up, cfg.code_points, bound, cfg.seed)
    a = np.cross(up, [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    rows = []
    for axis, value in BASIN_STARTS:
        h = Hypothesis(recon.mean_latent,
                       yaw=math.radians(value) if axis == "yaw" else 0.0,
                       delta=a * value / (1000 * recon.scale) if axis == "offset_mm"
                       else np.zeros(3),
                       log_scale=math.log(value) if axis == "size" else 0.0)
        h = dataclasses.replace(h, latent=matched_codes(recon.decoder, recon.training_latents,
                                                        samples, [h], recon.fit_config)[0])
        h = registered_offsets(recon.decoder, samples, [h], recon.table_level(), cfg,
                               recon.fit_config)[0]
        fit = fit_placement(recon.decoder, points, sdf, up, [h], cfg, recon.fit_config,
                            iterations=cfg.search_iterations + cfg.polish_iterations,
                            lower_bound=bound, contact_points=recon.contact_points())
        err = placement_error_of(*recon.placement(fit.best), d["truth_pose"], d["truth_scale"])
        rows.append({"object": spec, "start": axis, "value": value,
                     "loss_m": fit.best.loss * recon.scale, **err})
        print(f"{spec:24s} start {axis} {value:>5}: loss {fit.best.loss * recon.scale * 1e6:6.1f}"
              f" um, ends centre {err['placement_position_error_mm']:5.1f} mm size "
              f"{err['placement_scale_error_pct']:6.1f} % yaw {err['placement_yaw_error_deg']:6.1f}"
              " deg", flush=True)
    return rows


def rungs(spec: str, seed: int, error: str, placement: dict, free_space: dict | None = None
          ) -> dict:
    """Where one search loses the truth: every start's placement error at each rung's end (the
    halving's windowed loss beside it), the same told placement and touches as `fit`."""
    import torch

    torch.set_num_threads(1)
    from touchsdf_recon.reconstructor import Reconstructor
    from touchsdf_sim.placement_prior import PlacementError, placement_error_of, told_placement

    with open(_touches_path(spec, error, seed), "rb") as fh:
        d = pickle.load(fh)
    recon = Reconstructor(_recon_config({"mode": "estimate", **placement}, free_space=free_space))
    told = told_placement(d["truth_pose"], d["truth_scale"], PlacementError.parse(error), seed,
                          d["spec"], 0.0)
    recon.set_object(*told)
    trace: list[dict] = []
    searching = True

    def observe(rung: int, origins: list[int], hypotheses) -> None:
        nonlocal searching
        searching = searching and not (rung == 0 and trace)  # rung 0 again: the polish
        if searching:
            trace.extend({"rung": rung, "start": origin, "loss_m": h.loss * told[1],
                          **placement_error_of(*recon.placement(h), d["truth_pose"],
                                               d["truth_scale"])}
                         for origin, h in zip(origins, hypotheses, strict=True))

    recon.on_placement_rung = observe
    _add_touches(recon, d["patches"])
    recon.fit()
    final = placement_error_of(*recon.placement(), d["truth_pose"], d["truth_scale"])
    starts = [t for t in trace if t["rung"] == 0]
    # the start nearest the truth: within half the yaw spacing, then the nearest size
    spacing = 360.0 / recon.config.placement.yaw_hypotheses
    near = min(starts, key=lambda t: (t["placement_yaw_error_deg"] > spacing / 2,
                                      abs(t["placement_scale_error_pct"]),
                                      t["placement_position_error_mm"]))
    told_err = placement_error_of(*told, d["truth_pose"], d["truth_scale"])
    print(f"{spec} seed {seed}: told {_error_text(told_err)}; nearest start #{near['start']}: "
          f"{_error_text(near)}")
    for rung in sorted({t["rung"] for t in trace})[1:]:
        rows = sorted((t for t in trace if t["rung"] == rung), key=lambda t: t["loss_m"])
        nearest = [i for i, t in enumerate(rows) if t["start"] == near["start"]]
        print(f"  rung {rung}: {len(rows)} hypotheses; the nearest start "
              + (f"ranks {nearest[0] + 1} ({_error_text(rows[nearest[0]])}, loss "
                 f"{rows[nearest[0]]['loss_m'] * 1e6:.0f} um)" if nearest else "is gone")
              + f"; best #{rows[0]['start']} ({_error_text(rows[0])}, loss "
              f"{rows[0]['loss_m'] * 1e6:.0f} um)")
    print(f"  ends {_error_text(final)}")
    return {"object": spec, "seed": seed, "nearest_start": near["start"], "trace": trace,
            "final": final}


def _error_text(err: dict) -> str:
    """'12.3 mm, +4.5 %, 30 deg' from placement_error_of's fields (a trace row has them)."""
    return (f"{err['placement_position_error_mm']:.1f} mm, "
            f"{err['placement_scale_error_pct']:+.1f} %, {err['placement_yaw_error_deg']:.0f} deg")


def section(spec: str, seed: int, error: str, variants: list[dict], output: Path) -> None:
    """Cross-sections of one object's known-placement fit (one column per patches: variant):
    the true surface (black), the fitted zero level (red) and the patch points within 0.01 of
    the plane (blue), in the vertical planes x = 0 and z = 0 of the normalised frame (+y up)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import torch
    from touchsdf_recon.sdf_data import signed_distance

    with open(_touches_path(spec, error, seed), "rb") as fh:
        d = pickle.load(fh)
    extent = 1.1 * float(np.abs(d["vertices"]).max())
    grid = np.linspace(-extent, extent, 160)
    a, b = np.meshgrid(grid, grid, indexing="xy")
    planes = {}  # the plane's normal axis -> (in-plane axes, grid points, true SDF there)
    for axis in (0, 2):
        u, v = [i for i in range(3) if i != axis]
        plane = np.zeros((a.size, 3), np.float32)
        plane[:, u], plane[:, v] = a.ravel(), b.ravel()
        planes[axis] = (u, v, plane,
                        signed_distance(plane.astype(np.float64), d["vertices"], d["faces"]))
    fig, axes = plt.subplots(2, len(variants), figsize=(4.5 * len(variants), 9), squeeze=False)
    for col, patches in enumerate(variants):
        config = _recon_config(patches=patches)
        recon = _known_recon(d, config)
        fit = recon.fit()
        touched = np.concatenate([recon.patches[i].points for i in recon.touch_ids])
        for row, (axis, (u, v, plane, true)) in enumerate(planes.items()):
            with torch.no_grad():
                fitted = recon.decoder(torch.as_tensor(plane)[None],
                                       fit.result.latent[None])[0].float().numpy()
            ax = axes[row, col]
            ax.contour(a, b, true.reshape(a.shape), [0], colors="k", linewidths=1)
            ax.contour(a, b, fitted.reshape(a.shape), [0], colors="r", linewidths=1)
            near = np.abs(touched[:, axis]) < 0.01
            ax.plot(touched[near, u], touched[near, v], "b.", ms=2)
            ax.set_aspect("equal")
            ax.set_xlabel("xyz"[u])
            ax.set_ylabel("xyz"[v])
            ax.set_title(f"offsets {list(config.patches.offsets)}, {'xyz'[axis]} = 0\n"
                         f"fit loss {fit.result.loss:.5f}", fontsize=9)
    fig.suptitle(f"{spec}, {len(d['patches'])} touches (seed {seed}), known placement: truth "
                 "(black), fit (red), patch points (blue)", fontsize=10)
    fig.tight_layout()
    output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(output, dpi=80)
    print(f"wrote {output}")


def _known(seed: int, reference: str = "known") -> dict[str, float]:
    """CD30k of the known-placement fits: tag ``reference`` of this tool (seed 0's plain
    'known' is the committed docs/results/placement_known.csv, which ran in bf16 on AMX: fit a
    reference here to compare at this machine's precision)."""
    if seed == 0 and reference == "known":
        with open(ROOT / "docs" / "results" / "placement_known.csv") as fh:
            return {r["object"]: float(r["chamfer_distance_30k"]) for r in csv.DictReader(fh)}
    path = OUT / f"{reference}_s{seed}.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path} missing: run `fit {reference} --seed {seed} "
                                "--placement '{\"mode\": \"known\"}'` first")
    return {r["object"]: r["cd30k"] for r in json.loads(path.read_text())}


def _is_procedural(spec: str) -> bool:
    return spec.split(":")[1].isdigit()


def compare(tags: list[str], reference: str = "known") -> None:
    print("| variant | split | runs | ratio of mean CD30k | median ratio | F@1% | fit (s) |")
    print("|---|---|---|---|---|---|---|")
    for tag in tags:
        rows = []
        for path in sorted(OUT.glob(f"{tag}_s*.json")):
            seed = int(path.stem.rsplit("_s", 1)[1])
            known = _known(seed, reference)
            rows += [(r, known[r["object"]]) for r in json.loads(path.read_text())]
        for split, keep in (("procedural", True), ("real", False)):
            rs = [(r, k) for r, k in rows if _is_procedural(r["object"]) == keep]
            if not rs:
                continue
            ratio = np.mean([r["cd30k"] for r, _ in rs]) / np.mean([k for _, k in rs])
            median = np.median([r["cd30k"] / k for r, k in rs])
            print(f"| {tag} | {split} | {len(rs)} | {ratio:.2f}x | {median:.2f}x | "
                  f"{np.mean([r['f1'] for r, _ in rs]):.3f} | "
                  f"{np.mean([r['fit_s'] for r, _ in rs]):.1f} |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    c = sub.add_parser("collect", help="simulate and perceive the touches once")
    f = sub.add_parser("fit", help="fit every collected object with a placement variant")
    for p in (c, f):
        p.add_argument("--workers", type=int, default=2)
        p.add_argument("--objects", nargs="+", default=OBJECTS, metavar="SPEC",
                       help="a subset of the 22 objects (default: all)")
    f.add_argument("tag")
    f.add_argument("--placement", default="{}", help="JSON of recon.yaml placement: overrides")
    f.add_argument("--patches", default="{}",
                   help='JSON of recon.yaml patches: overrides (e.g. {"offsets": [0.01, -0.0025]})')
    f.add_argument("--from-truth", action="store_true", help="told = the true placement")
    f.add_argument("--mirror", action="store_true",
                   help="add each patch's mirror images through its category's symmetry planes "
                   "(MIRROR_AXES; known placement only)")
    f.add_argument("--checkpoints", type=int, nargs="*", default=[],
                   help="touch counts fitted before the last (a chain, as in evaluate --touches "
                   "or a live graph whose fits land at these counts); default: one fit")
    b = sub.add_parser("basin", help="joint fits from the truth moved along one axis at a time")
    b.add_argument("objects", nargs="+", metavar="SPEC")
    b.add_argument("--placement", default="{}", help="JSON of recon.yaml placement: overrides")
    t = sub.add_parser("targets", help="the fit samples' target SDFs against the true SDF")
    t.add_argument("--patches", default="{}", help="JSON of recon.yaml patches: overrides")
    r = sub.add_parser("rungs", help="every start's placement error at each rung of a search")
    r.add_argument("objects", nargs="+", metavar="SPEC")
    r.add_argument("--placement", default="{}", help="JSON of recon.yaml placement: overrides")
    for p in (f, r):
        p.add_argument("--free-space", default="{}",
                       help='JSON of recon.yaml sensor_free_space: overrides (e.g. {"enabled": '
                       'true}; touches collected with their sensor poses)')
    x = sub.add_parser("section", help="cross-sections of one object's known-placement fits")
    x.add_argument("object")
    x.add_argument("--patches", nargs="+", default=["{}"],
                   help="one JSON of recon.yaml patches: overrides per column")
    x.add_argument("--output", type=Path, required=True, help="PNG")
    for p in (c, f, t, x, b, r):  # which collected touches (collect: which to collect)
        p.add_argument("--seed", type=int, default=0)
        p.add_argument("--error", default="0.02,0.2,any,0", help="told error POS,SCALE,YAW,TILT")
    k = sub.add_parser("compare", help="table of fitted variants over every draw")
    k.add_argument("tags", nargs="+")
    k.add_argument("--known", default="known", metavar="TAG",
                   help="the known-placement reference, a fitted tag (default: known)")
    args = parser.parse_args(argv)
    try:
        if args.command == "section":
            section(args.object, args.seed, args.error, [json.loads(v) for v in args.patches],
                    args.output)
            return 0
        if args.command == "basin":
            rows = [r for spec in args.objects
                    for r in basin(spec, args.seed, args.error, json.loads(args.placement))]
            OUT.mkdir(parents=True, exist_ok=True)
            (OUT / f"basin_s{args.seed}.json").write_text(json.dumps(rows, indent=1))
            return 0
        if args.command == "rungs":
            out = [rungs(spec, args.seed, args.error, json.loads(args.placement),
                         json.loads(args.free_space))
                   for spec in args.objects]
            OUT.mkdir(parents=True, exist_ok=True)
            (OUT / f"rungs_s{args.seed}.json").write_text(json.dumps(out, indent=1))
            return 0
        if args.command == "targets":
            targets(args.seed, args.error, json.loads(args.patches))
            return 0
        if args.command == "compare":
            compare(args.tags, args.known)
            return 0
        if args.command == "collect":
            with ProcessPoolExecutor(args.workers) as pool:
                jobs = [(s, args.error, args.seed) for s in args.objects]
                for line in pool.map(_collect_one, jobs):
                    print(line, flush=True)
            return 0
        placement, patches = json.loads(args.placement), json.loads(args.patches)
        if args.mirror and placement.get("mode") != "known":
            raise ValueError('--mirror needs the true frame: --placement \'{"mode": "known"}\'')
        paths = [_touches_path(s, args.error, args.seed) for s in args.objects]
        missing = [p.name for p in paths if not p.is_file()]
        if missing:
            raise FileNotFoundError(f"no touches for {missing[0]} (run collect --seed "
                                    f"{args.seed} --error {args.error})")
        rows = []
        with ProcessPoolExecutor(args.workers) as pool:
            jobs = [(p, placement, patches, args.from_truth, args.error, args.seed,
                     set(args.checkpoints), args.mirror, json.loads(args.free_space))
                    for p in paths]
            for r in pool.map(_fit_one, jobs):
                rows.append(r)  # printed as they come, in order: a stopped run shows its rows
                print(f"{r['object']:24s} CD30k {r['cd30k']:.5f} F@1% {r['f1']:.2f} loss "
                      f"{r['loss_m'] * 1e6:6.1f} um centre "
                      f"{r['placement_position_error_mm']:5.1f} mm "
                      f"size {r['placement_scale_error_pct']:6.1f} % "
                      f"yaw {r['placement_yaw_error_deg']:4.0f} deg, {r['fit_s']:.1f} s",
                      flush=True)
        OUT.mkdir(parents=True, exist_ok=True)
        (OUT / f"{args.tag}_s{args.seed}.json").write_text(json.dumps(rows, indent=1))
        return 0
    except (FileNotFoundError, ValueError, json.JSONDecodeError) as err:
        print(f"placement_search_dev: error: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
