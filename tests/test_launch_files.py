"""The launch files for full ROS installs name the same executables and parameter files as
`bringup` (which is what runs here, without the launch CLI)."""

from __future__ import annotations

import argparse
from pathlib import Path

import yaml

LAUNCH = Path(__file__).resolve().parents[1] / "src" / "touchsdf_bringup" / "launch"


def launch_nodes(path: Path) -> dict[tuple[str, str], list[str]]:
    """(package, executable) -> parameter files named, for every node in a YAML launch file."""
    found: dict[tuple[str, str], list[str]] = {}

    def walk(items):
        for item in items:
            if "group" in item:
                walk(item["group"])
            if "node" in item:
                node = item["node"]
                files = [p["from"].rsplit("/", 1)[-1] for p in node.get("param", []) if "from" in p]
                found[(node["pkg"], node["exec"])] = files
                assert node.get("pkg") and node.get("exec"), f"{path}: node without pkg/exec"

    walk(yaml.safe_load(path.read_text())["launch"])
    return found


def bringup_nodes(tmp_path) -> dict[tuple[str, str], list[str]]:
    from touchsdf_bringup import bringup

    args = argparse.Namespace(object="mug:1003", touches=20, rate=2.0, seed=0, mode=None,
                              no_record=True, model_dir=None,
                              record_topics=["tactile"])
    specs = bringup.graph_specs(args, tmp_path)
    return {(s.package, s.executable): [Path(s.params_file).name] if s.params_file else []
            for s in specs}


def test_live_launch_matches_bringup(tmp_path):
    assert launch_nodes(LAUNCH / "live.launch.yaml") == bringup_nodes(tmp_path)


def test_replay_launch_runs_perception_and_recon_with_bringups_parameters(tmp_path):
    live = bringup_nodes(tmp_path)
    replay = launch_nodes(LAUNCH / "replay.launch.yaml")
    assert set(replay) == {("touchsdf_perception", "perception_node"),
                           ("touchsdf_recon", "recon_node")}
    for key, files in replay.items():
        assert files == live[key], f"{key}: replay uses {files}, bringup {live[key]}"


def test_parameter_files_exist_and_are_ros_parameter_files():
    config = LAUNCH.parent / "config"
    for name in ("sim.yaml", "perception.yaml", "recon.yaml"):
        data = yaml.safe_load((config / name).read_text())
        assert "ros__parameters" in data["/**"], f"{name} is not a ROS 2 parameter file"
