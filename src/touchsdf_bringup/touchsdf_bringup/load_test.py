"""load_test: drive perception_node and recon_node with contacts at a fixed rate, count every one.

    load_test --rate 50 --duration 60 --output runs/load_50hz

Plays the part of a tactile driver: it simulates `--distinct` real contacts of one object
(SimSession, floating sensor), then publishes them in a loop on `tactile` with the contract's QoS
and fresh touch ids at `--rate` contacts per second for `--duration` seconds, while
perception_node and recon_node run as processes (exactly what `ros2 run` starts). It samples each
node's resident memory (/proc) and /diagnostics every second, waits for the backlog to drain,
and reports delivered, processed, coalesced and dropped counts, queue depths and peak memory per
node (OUTPUT/load_test.json and a markdown table on stdout). Exit 1 when a contact was lost
(published but neither processed nor counted as dropped by a node) or the pipeline did not drain.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from touchsdf_common.cli import interruptible
from touchsdf_sim.object_args import add_object_options, object_spec


@dataclass
class NodeSample:
    """One second of one node: resident memory and its latest diagnostics values."""

    t_s: float
    rss_mb: float
    values: dict[str, str] = field(default_factory=dict)


def rss_mb(pid: int) -> tuple[float, float]:
    """(VmRSS, VmHWM) of a process in MiB, from /proc (0 when it is gone)."""
    out = {"VmRSS": 0.0, "VmHWM": 0.0}
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            key, _, value = line.partition(":")
            if key in out:
                out[key] = float(value.split()[0]) / 1024.0
    except OSError:
        pass
    return out["VmRSS"], out["VmHWM"]


def simulate_contacts(object_spec: str, count: int, seed: int) -> tuple[list, object]:
    """`count` successful real touches (floating sensor, whole surface) and the placement."""
    from touchsdf_sim.session import SimSession

    session = SimSession(object_spec, seed=seed, arm="none", accessible_only=False)
    contacts, attempts = [], 0
    try:
        while len(contacts) < count and attempts < 20 * count:
            attempts += 1
            result = session.touch()
            if result.ok:
                contacts.append(result)
        return contacts, session.placement
    finally:
        session.close()


def _int(values: dict[str, str], key: str) -> int:
    try:
        return int(float(values.get(key, 0)))
    except ValueError:
        return 0


def run(rate_hz: float, duration_s: float, output: Path, *, object_spec: str = "mug:1003",
        distinct: int = 100, seed: int = 0, drain_timeout_s: float = 300.0,
        echo: bool = False) -> dict:
    """The whole load test; returns the report (also written to output/load_test.json)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from touchsdf_msgs_py import array_to_image, matrix_to_pose
    from touchsdf_msgs_py import topics as contract

    from touchsdf_bringup.processes import NodeSpec, ProcessGroup
    from touchsdf_bringup.spinner import BackgroundSpinner
    from touchsdf_msgs.msg import ObjectInfo, TactileContact

    output.mkdir(parents=True, exist_ok=True)
    contacts, placement = simulate_contacts(object_spec, distinct, seed)
    if not contacts:
        raise RuntimeError(f"no touch of {object_spec} succeeded")
    total = int(round(rate_hz * duration_s))
    session_dir = output / "sessions"  # recon's session store (on, as in normal use)
    ns = "/touchsdf"
    specs = [NodeSpec("touchsdf_perception", "perception_node", "perception_node", ns),
             NodeSpec("touchsdf_recon", "recon_node", "recon_node", ns,
                      params={"session_dir": str(session_dir)})]
    rclpy.init()
    node = rclpy.create_node("load_test", namespace=ns)
    latest: dict[str, dict[str, str]] = {}
    lock = threading.Lock()

    def on_diagnostics(msg: DiagnosticArray) -> None:
        with lock:
            for status in msg.status:
                latest[status.name] = {kv.key: kv.value for kv in status.values}

    node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, on_diagnostics,
                             contract.DIAGNOSTICS_QOS)
    contact_pub = node.create_publisher(TactileContact, contract.TACTILE, contract.TACTILE_QOS)
    object_pub = node.create_publisher(ObjectInfo, contract.OBJECT, contract.OBJECT_QOS)
    spinner = BackgroundSpinner(node)
    group = ProcessGroup(output, echo=echo)
    samples: dict[str, list[NodeSample]] = {s.name: [] for s in specs}
    report: dict = {"rate_hz": rate_hz, "duration_s": duration_s, "object": object_spec,
                    "distinct_contacts": len(contacts), "contacts": total}
    try:
        procs = {s.name: group.start(s) for s in specs}
        deadline = time.monotonic() + 120
        while (contact_pub.get_subscription_count() < 1
               or node.count_subscribers(f"{ns}/{contract.LOCAL_SURFACE}") < 1):
            if time.monotonic() > deadline or group.failed():
                raise RuntimeError(f"nodes did not come up: {group.failed()}")
            time.sleep(0.1)
        info = ObjectInfo(object_id=placement.object_id, category=placement.category,
                          scale=float(placement.scale), pose=matrix_to_pose(placement.pose))
        info.header.frame_id = "world"
        info.header.stamp = node.get_clock().now().to_msg()
        object_pub.publish(info)
        messages = []
        for c in contacts:
            msg = TactileContact(object_id=placement.object_id, in_contact=True,
                                 mean_intensity=float(c.mean_intensity))
            msg.header.frame_id = "world"
            msg.image = array_to_image(c.penetration_map.astype(np.float32))
            msg.sensor_pose = matrix_to_pose(c.sensor_pose)
            messages.append(msg)
        time.sleep(1.0)  # ObjectInfo first

        def sample(t0: float) -> None:
            with lock:
                snapshot = {k: dict(v) for k, v in latest.items()}
            for name, proc in procs.items():
                values = snapshot.get(f"{ns}/{name}", {})
                samples[name].append(NodeSample(time.monotonic() - t0, rss_mb(proc.pid)[0],
                                                values))

        t0 = time.monotonic()
        next_sample = t0
        for i in range(total):
            due = t0 + i / rate_hz
            while (now := time.monotonic()) < due:
                if now >= next_sample:
                    sample(t0)
                    next_sample += 1.0
                time.sleep(min(due - now, 0.005))
            msg = messages[i % len(messages)]
            msg.touch_id = i
            msg.header.stamp = node.get_clock().now().to_msg()
            msg.image.header = msg.header
            contact_pub.publish(msg)
        publish_s = time.monotonic() - t0
        report["achieved_rate_hz"] = total / publish_s

        def drained() -> bool:
            with lock:
                perception = latest.get(f"{ns}/perception_node", {})
                recon = latest.get(f"{ns}/recon_node", {})
            handled = _int(perception, "published") + _int(perception, "rejected.total")
            absorbed = _int(recon, "touches") + _int(recon, "rejected.total")
            return handled >= total and absorbed >= _int(perception, "published") and \
                _int(recon, "queue_depth") == 0

        drain_deadline = time.monotonic() + drain_timeout_s
        while not drained() and time.monotonic() < drain_deadline and not group.failed():
            if time.monotonic() >= next_sample:
                sample(t0)
                next_sample += 1.0
            time.sleep(0.05)
        time.sleep(2.5)  # two more diagnostics periods: final counts
        sample(t0)
        report["drained"] = drained()
        report["drain_s"] = time.monotonic() - t0 - publish_s
        report["failed_processes"] = group.failed()
        for name, proc in procs.items():
            report.setdefault("peak_rss_mb", {})[name] = rss_mb(proc.pid)[1]
    finally:
        codes = group.stop()
        spinner.close()
    report["exit_codes"] = codes
    report.update(_summarise(samples, total))
    (output / "load_test.json").write_text(json.dumps(report, indent=1, default=str) + "\n")
    (output / "samples.json").write_text(json.dumps(
        {k: [asdict(s) for s in v] for k, v in samples.items()}) + "\n")
    return report


def _summarise(samples: dict[str, list[NodeSample]], total: int) -> dict:
    """Counts from the last diagnostics, maxima over the run, memory at the half and the end."""
    perception = samples["perception_node"][-1].values if samples["perception_node"] else {}
    recon = samples["recon_node"][-1].values if samples["recon_node"] else {}
    out = {
        "perception": {k: v for k, v in perception.items() if k != "last_error"},
        "recon": {k: v for k, v in recon.items() if k != "last_error"},
        "max_queue_depth": {n: max((_int(s.values, "queue_depth") for s in v), default=0)
                            for n, v in samples.items()},
        "max_batch": max((_int(s.values, "last_batch_size") for s in samples["perception_node"]),
                         default=0),
    }
    for name, series in samples.items():
        if series:
            half = series[len(series) // 2]
            out.setdefault("rss_mb", {})[name] = {
                "start": series[0].rss_mb, "half": half.rss_mb, "end": series[-1].rss_mb,
                "max": max(s.rss_mb for s in series)}
    perception_dropped = _int(perception, "rejected.total")
    recon_dropped = _int(recon, "rejected.total")
    processed = _int(perception, "published")
    out["counts"] = {
        "published_by_driver": total,
        "perception_received": _int(perception, "received"),
        "perception_published": processed,
        "perception_dropped": perception_dropped,
        "recon_received": _int(recon, "received"),
        "recon_touches": _int(recon, "touches"),
        "recon_coalesced": _int(recon, "coalesced"),
        "recon_fits": _int(recon, "fits"),
        "recon_dropped": recon_dropped,
    }
    out["lost"] = (total - _int(perception, "received")) + (processed - _int(recon, "received"))
    return out


def markdown(report: dict) -> str:
    """The report as the tables docs/reliability.md shows."""
    c = report["counts"]
    lines = [f"Load: {report['contacts']} contacts at {report['rate_hz']:g} Hz "
             f"(achieved {report['achieved_rate_hz']:.1f} Hz) for {report['duration_s']:g} s, "
             f"{report['distinct_contacts']} distinct simulated contacts of {report['object']}; "
             f"backlog drained {report['drain_s']:.1f} s after the last contact "
             f"({'yes' if report['drained'] else 'NO'}).", "",
             "| stage | count |", "|---|---|"]
    lines += [f"| {k.replace('_', ' ')} | {v} |" for k, v in c.items()]
    lines += [f"| lost (published, never received) | {report['lost']} |", "",
              "| node | peak RSS MiB | RSS at start / half / end MiB | max queue depth |",
              "|---|---|---|---|"]
    for name, peak in report["peak_rss_mb"].items():
        r = report["rss_mb"].get(name, {})
        lines.append(f"| {name} | {peak:.0f} | {r.get('start', 0):.0f} / {r.get('half', 0):.0f} /"
                     f" {r.get('end', 0):.0f} | {report['max_queue_depth'].get(name, 0)} |")
    lines += ["", f"perception batches up to {report['max_batch']} contacts; recon "
              f"{c['recon_fits']} fits for {c['recon_touches']} touches "
              f"({c['recon_coalesced']} touches coalesced into a later fit)."]
    return "\n".join(lines)


@interruptible("load_test", "the nodes were stopped, no report was written")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="load_test", description=__doc__.split("\n\n")[0])
    parser.add_argument("--rate", type=float, default=50.0, help="contacts per second")
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of publishing")
    parser.add_argument("--object", default="mug:1003")
    parser.add_argument("--distinct", type=int, default=100,
                        help="real contacts simulated and then cycled with fresh touch ids")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--drain-timeout", type=float, default=300.0)
    parser.add_argument("--output", type=Path, required=True)
    parser.add_argument("--echo", action="store_true", help="stream the nodes' logs")
    add_object_options(parser, size=False)
    args = parser.parse_args(argv)
    if not (args.rate > 0 and args.duration > 0 and args.distinct > 0):
        print("load_test: error: --rate, --duration and --distinct must be > 0", file=sys.stderr)
        return 2
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    try:
        report = run(args.rate, args.duration, args.output,
                     object_spec=object_spec(args.object, args),
                     distinct=args.distinct, seed=args.seed,
                     drain_timeout_s=args.drain_timeout, echo=args.echo)
    except (RuntimeError, ValueError) as err:
        print(f"load_test: error: {err}", file=sys.stderr)
        return 1
    print(markdown(report))
    ok = report["drained"] and report["lost"] == 0 and not report["failed_processes"]
    if not ok:
        print(f"load_test: FAILED: lost {report['lost']}, drained {report['drained']}, "
              f"failed processes {report['failed_processes']}", file=sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
