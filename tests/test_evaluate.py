"""evaluate and reconstruct_object on a tiny run: two objects, two touch counts."""

from __future__ import annotations

import contextlib
import csv
import json
import subprocess
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def fast_recon_config(tmp_path) -> Path:
    """The shipped recon config with coarse meshes and short fits, to keep the test quick."""
    data = yaml.safe_load((ROOT / "src/touchsdf_recon/config/recon.yaml").read_text())
    data["live_meshing"].update(resolution=32, coarse_resolution=8)
    data["final_meshing"].update(resolution=64, coarse_resolution=16)
    data["latent_fit"].update(max_iterations=60, max_iterations_warm=30, min_iterations=20)
    path = tmp_path / "recon_fast.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def tool(name: str) -> str:
    return str(ROOT / "install/touchsdf_bringup/lib/touchsdf_bringup" / name)


def test_evaluate_tiny_run_writes_rows_tables_and_resumes(tmp_path, fast_recon_config):
    out = tmp_path / "eval"
    argv = [tool("evaluate"), "--categories", "bottle", "jar", "--instances", "1000",
            "--touches", "1", "2", "--mode", "analytic", "--workers", "1", "--baselines",
            "--recon-config", str(fast_recon_config), "--output", str(out)]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert sorted((r["object"], int(r["touches"])) for r in rows) == [
        ("bottle:1000", 1), ("bottle:1000", 2), ("jar:1000", 1), ("jar:1000", 2)]
    for r in rows:
        assert r["split"] == "unseen" and float(r["chamfer_distance"]) > 0
        assert float(r["points_chamfer_distance"]) > 0 and r["nearest_training_shape_nearest"]
    summary = (out / "summary.md").read_text()
    assert "| bottle |" in summary and "| **mean** |" in summary and "convex hull" in summary
    assert (out / "cd_vs_touches.png").stat().st_size > 5000
    # resumable: a second call finds both runs done and runs nothing new
    again = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and "0 new run(s)" in again.stdout, again.stdout[-2000:]


def test_reconstruct_object_on_a_mesh_file_of_any_size_and_placement(tmp_path, fast_recon_config):
    """A user's mesh, 3 m tall and far from the origin: the result comes back in its frame."""
    import numpy as np
    import trimesh
    from touchsdf_objects.objects import procedural_object

    obj = procedural_object("bottle", 1001)
    offset, size = np.array([10.0, -4.0, 2.0]), 3.0
    path = tmp_path / "big_bottle.obj"
    trimesh.Trimesh(obj.vertices * size + offset, obj.faces).export(path)
    out = tmp_path / "ro"
    done = subprocess.run([tool("reconstruct_object"), "--object", str(path), "--touches", "3",
                           "--seed", "1", "--output", str(out), "--mode", "analytic",
                           "--recon-config", str(fast_recon_config)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("chamfer_distance", "chamfer_distance_30k", "fscore_1pct", "touches_used",
                "time_s"):
        assert key in metrics, key
    assert metrics["touches_used"] == 3
    mesh = trimesh.load(out / "mesh.obj", process=False)
    centre = (mesh.bounds[0] + mesh.bounds[1]) / 2
    assert np.linalg.norm(centre - offset) < 0.5 * size, "mesh.obj must be in the input's frame"
    touches = np.load(out / "touches.npz")
    assert touches["sensor_pose_world"].shape == (3, 4, 4)
    assert not touches["suggested"].any(), "random touches are never suggestions"
    assert set(touches["touch_of_point"]) == {0, 1, 2}
    from scipy.spatial import cKDTree

    surface = trimesh.Trimesh(obj.vertices * size + offset, obj.faces).sample(200000)
    on_surface = cKDTree(surface).query(touches["points"])[0]
    assert np.median(on_surface) < 0.01 * size, (
        f"touched points should lie on the input mesh (median {np.median(on_surface):.4f} m off)")


def test_reconstruct_object_keeps_which_touches_were_suggested(tmp_path, fast_recon_config):
    """touches.npz says where each touch went and whether recon suggested it: the first touch
    is random (nothing is fitted yet), later ones mostly suggestions (every 3rd random)."""
    import numpy as np

    out = tmp_path / "active"
    done = subprocess.run([tool("reconstruct_object"), "--object", "bowl:1000", "--touches", "5",
                           "--seed", "0", "--output", str(out), "--mode", "analytic",
                           "--strategy", "active", "--recon-config", str(fast_recon_config)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    metrics = json.loads((out / "metrics.json").read_text())
    touches = np.load(out / "touches.npz")
    suggested = touches["suggested"]
    assert len(suggested) == metrics["touches_used"] == 5
    assert not suggested[0], "the first touch comes before any fit: a random target"
    assert 1 <= suggested.sum() <= metrics["active_suggested"], (
        f"{suggested.tolist()} against {metrics['active_suggested']} suggestions touched")
    assert len(touches["points"]) == len(touches["touch_of_point"])


def test_reconstruct_object_bad_input_exits_with_one_line(tmp_path):
    done = subprocess.run([tool("reconstruct_object"), "--object", str(tmp_path / "nope.obj"),
                           "--touches", "2", "--output", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode != 0
    assert "reconstruct_object: error:" in done.stderr and "Traceback" not in done.stderr


def test_latent_projection_separates_clusters_and_writes_the_figure(tmp_path):
    import numpy as np
    from touchsdf_bringup.latent_projection import project

    rng = np.random.default_rng(0)
    a = rng.normal(0, 0.01, (20, 16)) + 1.0
    b = rng.normal(0, 0.01, (20, 16)) - 1.0
    xy, ratio = project(np.concatenate([a, b]))
    assert ratio[0] > 0.9, "two far clusters: the first component explains nearly everything"
    assert (xy[:20, 0] > 0).all() != (xy[20:, 0] > 0).all(), "clusters on opposite sides of PC 1"
    out = tmp_path / "latent.png"
    done = subprocess.run([tool("latent_projection"), "--output", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    from touchsdf_recon.model_io import load_latents
    from touchsdf_recon.reconstructor import package_path

    codes = len(load_latents(package_path("models", "deepsdf_cpu"))[1])
    assert out.stat().st_size > 10000 and f"{codes} codes" in done.stdout, (
        f"the shipped model has {codes} training codes: {done.stdout}")


def test_evaluate_rotations_category_models_and_gallery(tmp_path, fast_recon_config):
    """--rotations: rows carry rotation_axis/rotation_deg and a pose table; --deepsdf-dir
    with {category} picks each object's model; --gallery draws the kept meshes and patches."""
    shipped = ROOT / "src/touchsdf_recon/models/deepsdf_cpu"
    (tmp_path / "deepsdf_bottle").symlink_to(shipped)
    out = tmp_path / "eval"
    png = tmp_path / "gallery.png"
    argv = [tool("evaluate"), "--categories", "bottle", "--instances", "1000",
            "--touches", "1", "2", "--mode", "analytic", "--workers", "1",
            "--rotations", "none", "x:10", "--deepsdf-dir", str(tmp_path / "deepsdf_{category}"),
            "--gallery", str(png), "--recon-config", str(fast_recon_config), "--output", str(out)]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert sorted((r["rotation_axis"], float(r["rotation_deg"]), int(r["touches"])) for r in rows) \
        == [("none", 0.0, 1), ("none", 0.0, 2), ("x", 10.0, 1), ("x", 10.0, 2)]
    assert {r["deepsdf_model"] for r in rows} == {str(tmp_path / "deepsdf_bottle")}
    from touchsdf_recon.precision import precision_label  # what recon.yaml's bf16: auto runs here
    assert {(r["fit_precision"], r["mesh_precision"]) for r in rows} == {
        (precision_label("auto"), precision_label("auto"))}, "rows must say the fit's precision"
    assert sorted(p.name for p in (out / "runs").glob("*.json")) == [
        "bottle_1000__seed0.json", "bottle_1000__seed0__rotx10.json"]
    summary = (out / "summary.md").read_text()
    assert "Pose sensitivity" in summary and "| x 10 deg | 1 |" in summary
    assert "(canonical pose)" in summary and "(x 10 deg pose)" in summary
    assert 10_000 < png.stat().st_size < 500_000
    # the same output with another model is refused rather than mixed
    other = [a if a != str(tmp_path / "deepsdf_{category}") else str(shipped) for a in argv]
    refused = subprocess.run(other, capture_output=True, text=True, timeout=300)
    assert refused.returncode == 2 and "another --output" in refused.stderr


def test_evaluate_takes_a_cnn_folder_and_image_noise_and_keeps_runs_apart(tmp_path,
                                                                          fast_recon_config):
    """--cnn-dir picks the touch CNN and --image-noise-mm the sensor noise; both are part of a
    run's setup, so a stored run made otherwise is refused instead of mixed in."""
    shipped = ROOT / "src/touchsdf_perception/models/touch_cnn_cpu"
    (tmp_path / "cnn").symlink_to(shipped)
    out = tmp_path / "eval"
    argv = [tool("evaluate"), "--categories", "bottle", "--instances", "1000", "--touches", "1",
            "--mode", "cnn", "--cnn-dir", str(tmp_path / "cnn"), "--image-noise-mm", "0.1",
            "--workers", "1", "--recon-config", str(fast_recon_config), "--output", str(out)]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert [(r["cnn_model"], float(r["image_noise_m"]), r["segment_contact"]) for r in rows] == \
        [(str(tmp_path / "cnn"), 1e-4, "True")]
    clean = [a for a in argv if a not in ("--image-noise-mm", "0.1")]
    done = subprocess.run(clean, capture_output=True, text=True, timeout=900)
    assert done.returncode == 2 and "was made with" in done.stderr, done.stderr[-2000:]
    bad = subprocess.run(argv[:-2] + ["--image-noise-mm", "9", "--output", str(tmp_path / "x")],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "--image-noise-mm must be 0..5" in bad.stderr, bad.stderr
    missing = subprocess.run(argv[:-2] + ["--touch-config", str(tmp_path / "none.yaml"),
                                          "--output", str(tmp_path / "y")],
                             capture_output=True, text=True, timeout=300)
    assert missing.returncode == 2 and "none.yaml" in missing.stderr.splitlines()[-1], \
        missing.stderr


@pytest.mark.parametrize("group", [False, True], ids=["parent", "process_group"])
def test_sigterm_to_evaluate_also_ends_its_pool_workers(tmp_path, group):
    """SIGTERM to evaluate alone, or to its whole process group (`timeout`, `kill -- -PGID`,
    `pkill -f evaluate`), ends the parent and its pool workers within seconds. The workers are
    forked from a parent whose SIGTERM handler raises KeyboardInterrupt; a worker that inherits
    it turns a SIGTERM into a failed job and carries on (seen: two orphaned workers still
    simulating minutes after the parent had exited)."""
    import os
    import signal
    import time

    from ros_harness import cpu_seconds, descendants, survivors

    out = tmp_path / "eval"
    # The shipped (full-length) fits at four checkpoints: each run takes tens of seconds even
    # on a fast machine, so no run can end in the few seconds between the workers' imports
    # and the SIGTERM (with the short test fits one did, on a faster CI machine).
    argv = [tool("evaluate"), "--categories", "bottle", "jar", "mug", "bowl", "--instances",
            "1000", "--touches", "20", "40", "60", "80", "--mode", "analytic", "--workers", "2",
            "--output", str(out)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # its own process group
    workers: dict[int, str | None] = {}  # pid -> start time (ros_harness.descendants)
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and proc.poll() is None:
            workers = descendants(proc.pid)
            if len(workers) >= 2:
                break
            time.sleep(0.5)
        assert len(workers) >= 2, f"evaluate did not start 2 workers (children {list(workers)})"
        # Inside the jobs (torch and pybullet imported: seconds of CPU each), not on a clock:
        # a worker that outlives the SIGTERM then shows whatever the machine's speed.
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and min(cpu_seconds(p) for p in workers) < 6.0:
            time.sleep(0.2)
        assert not list(out.glob("runs/*.json")), "a run ended before the SIGTERM: no test"
        sent = time.monotonic()
        if group:
            os.killpg(proc.pid, signal.SIGTERM)
        else:
            os.kill(proc.pid, signal.SIGTERM)
        try:
            _, stderr = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            pytest.fail("evaluate was still running 60 s after SIGTERM (its workers ran on)")
        took = time.monotonic() - sent
        assert proc.returncode == 0, stderr[-2000:]
        assert "interrupted" in stderr, stderr[-2000:]
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and survivors(workers, proc.pid):
            time.sleep(0.2)
        left = survivors(workers, proc.pid)
        assert not left, f"pool workers {left} outlived evaluate after SIGTERM"
        assert not list(out.glob("runs/*.json")), "a run ended before the SIGTERM: no test"
        assert took < 10, f"evaluate took {took:.0f} s to stop after SIGTERM"
    finally:
        for pid in [proc.pid, *workers]:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        if proc.poll() is None:
            proc.wait(timeout=10)
