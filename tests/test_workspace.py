"""The workspace layout that `colcon build` and `ros2 run` rely on, and the test harness itself."""

from __future__ import annotations

import importlib
import os
import re
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PYTHON_PACKAGES = ("touchsdf_sim", "touchsdf_perception", "touchsdf_recon", "touchsdf_bringup")


def declared_executables(package: str) -> dict[str, str]:
    text = (ROOT / "src" / package / "setup.py").read_text()
    return dict(re.findall(r'"(\w+) = ([\w.]+:\w+)"', text))


@pytest.mark.parametrize("package", ("touchsdf_msgs",) + PYTHON_PACKAGES)
def test_package_manifest_is_format_3_and_named_after_its_folder(package):
    root = ET.parse(ROOT / "src" / package / "package.xml").getroot()
    assert root.get("format") == "3", f"{package}/package.xml must be format 3"
    assert root.findtext("name") == package
    assert root.findtext("license"), f"{package}/package.xml names no license"


@pytest.mark.parametrize("package", PYTHON_PACKAGES)
def test_every_declared_executable_is_installed_where_ros2_run_looks(package):
    assert (ROOT / "src" / package / "resource" / package).is_file(), "ament resource marker"
    cfg = (ROOT / "src" / package / "setup.cfg").read_text()
    assert f"install_scripts=$base/lib/{package}" in cfg and f"script_dir=$base/lib/{package}" in cfg
    for exe, target in declared_executables(package).items():
        installed = ROOT / "install" / package / "lib" / package / exe
        assert installed.is_file(), f"{installed} missing (declared as {target}); run make setup"
        module, name = target.split(":")
        assert module == f"{package}.executables", (
            f"{exe} = {target}: every executable goes through its package's executables.py "
            "(touchsdf_common.cli.entry_point: quiet on a signal during the import)")
        code = getattr(importlib.import_module(module), name).module
        source = ROOT / "src" / package / (code.replace(".", "/") + ".py")
        assert source.is_file(), f"executable {exe} points at {code}, which has no {source}"
        assert "\ndef main(" in source.read_text(), f"{source} has no main() for {exe}"


def _entry_point_command(folder: Path, module: str, prog: str) -> tuple[list[str], dict]:
    """argv and environment of a process that runs cli.entry_point(module, prog) as a
    console script does, with ``folder`` (where the module is) on the path."""
    run = (f"import sys; from touchsdf_common.cli import entry_point; "
           f"sys.exit(entry_point({module!r}, {prog!r})())")
    env = {**os.environ, "PYTHONPATH": f"{folder}:{os.environ.get('PYTHONPATH', '')}"}
    return [sys.executable, "-c", run], env


SLOW_IMPORT = """import pathlib, sys, time
pathlib.Path(sys.argv[1]).write_text("importing")
time.sleep(60)
def main():
    return 0
"""


@pytest.mark.parametrize("sig", (signal.SIGINT, signal.SIGTERM), ids=lambda s: s.name)
def test_an_executable_stopped_while_importing_exits_0_with_one_line(tmp_path, sig):
    """cli.entry_point: a stop signal during the import (seconds for a node: torch, rclpy) ends
    the process with 0 and one line, not a KeyboardInterrupt traceback or death by signal."""
    (tmp_path / "slow_module.py").write_text(SLOW_IMPORT)
    marker = tmp_path / "marker"
    argv, env = _entry_point_command(tmp_path, "slow_module", "slow_tool")
    proc = subprocess.Popen([*argv, str(marker)], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 30
        while not marker.exists():
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.01)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=10)
    finally:
        proc.kill()
    assert proc.returncode == 0, f"exit {proc.returncode} after {sig.name}: {err}"
    assert err.strip() == f"slow_tool: {sig.name} while starting; stopped before it began", err


def test_an_executable_runs_its_main_under_the_handlers_it_found(tmp_path):
    """Once imported, main() runs with the signal handlers there were before (its own, e.g.
    spin_node's or @interruptible's, are installed by main itself) and its code is returned."""
    (tmp_path / "quick_module.py").write_text(
        "import signal\n"
        "def main():\n"
        "    return 7 if signal.getsignal(signal.SIGTERM) == signal.SIG_DFL else 1\n")
    argv, env = _entry_point_command(tmp_path, "quick_module", "quick_tool")
    done = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 7, f"exit {done.returncode}: {done.stderr}"


def test_a_signal_during_rclpy_init_stops_a_node_cleanly(tmp_path):
    """spin_node's handlers are in place before rclpy.init: a SIGINT that arrives during it
    (here sent by init itself) ends the node with exit code 0 and no traceback."""
    from ros_harness import DomainReservation

    script = tmp_path / "signal_in_init.py"
    script.write_text(
        "import os, signal, sys\n"
        "import rclpy\n"
        "from touchsdf_msgs_py.node_main import spin_node\n"
        "real_init = rclpy.init\n"
        "def init(*args, **kwargs):\n"
        "    os.kill(os.getpid(), signal.SIGINT)\n"
        "    return real_init(*args, **kwargs)\n"
        "rclpy.init = init\n"
        "made = []\n"
        "code = spin_node(lambda: made.append(1) or rclpy.create_node('probe'), 'probe')\n"
        "print(f'spin_node returned {code}, made {len(made)}', flush=True)\n"
        "sys.exit(code)\n")
    reservation = DomainReservation()
    try:
        env = {**os.environ, "ROS_DOMAIN_ID": str(reservation.domain_id)}
        done = subprocess.run([sys.executable, str(script)], env=env, capture_output=True,
                              text=True, timeout=120)
    finally:
        reservation.release()
    assert done.returncode == 0 and "Traceback" not in done.stderr, (
        f"exit {done.returncode}\n{done.stdout}\n{done.stderr}")
    assert "spin_node returned 0, made 1" in done.stdout, done.stdout


def test_harness_kills_and_reaps_a_process_that_ignores_signals(ros_graph, tmp_path):
    script = tmp_path / "stubborn.py"
    script.write_text(
        "import signal, time\n"
        "signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
        "signal.signal(signal.SIGTERM, signal.SIG_IGN)\n"
        "print('ready', flush=True)\n"
        "time.sleep(600)\n")
    proc = ros_graph.start_script(script)
    ros_graph.wait_until(lambda: "ready" in proc.log_text(), 30, "the script to start")
    started = time.monotonic()
    code = proc.stop(timeout_s=1.0)
    assert code == -9, f"expected SIGKILL after SIGINT/SIGTERM were ignored, got exit {code}"
    assert time.monotonic() - started < 15
    assert not proc.alive()


def test_harness_reports_a_dead_process_while_waiting(ros_graph, tmp_path):
    script = tmp_path / "dies.py"
    script.write_text("import sys; print('bye'); sys.exit(3)\n")
    ros_graph.start_script(script)
    with pytest.raises(AssertionError, match="exited with code 3"):
        ros_graph.wait_until(lambda: False, 30, "something that never happens")


def test_env_sh_puts_every_executable_on_path_once():
    """The README's commands run as typed after `source env.sh` (twice is harmless)."""
    names = [n for p in PYTHON_PACKAGES for n in declared_executables(p)]
    script = ("source env.sh && source env.sh && "
              + " && ".join(f"command -v {n}" for n in names)
              + ' && echo "$PATH"')
    done = subprocess.run(["bash", "-c", script], cwd=ROOT, capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, f"an executable is not on PATH:\n{done.stdout}{done.stderr}"
    found = done.stdout.splitlines()
    for name, path in zip(names, found, strict=False):
        assert "/install/" in path and path.endswith(f"/{name}"), (name, path)
    ours = [e for e in found[-1].split(":") if "/install/touchsdf_" in e]
    assert len(ours) == len(set(ours)), f"sourcing env.sh twice repeats PATH entries: {ours}"
