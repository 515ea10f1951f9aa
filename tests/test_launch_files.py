"""The launch files (for full ROS installs) start what `bringup` starts here, configured alike.

There is no launch CLI here, so a small model of the YAML launch frontend (the subset the files
use: arg, group, push_ros_namespace, node with param files and overrides, `if`, executable, and
the var / find-pkg-share / eval substitutions) evaluates each file for given launch arguments.
Each node's effective parameters (its declared defaults, then its parameter files, then the
overrides, as ROS applies them) are compared with those of the command line bringup builds for the
matching options, and each override is checked to take effect. The replay file's `ros2 bag play`
command must play exactly the topics its nodes consume and do not produce themselves, and this
project's `bag_play` must play the shipped bag with that command line.
"""

from __future__ import annotations

import ast
import importlib.util
import re
import shlex
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from touchsdf_msgs_py import topics

from touchsdf_bringup import bringup
from touchsdf_common.config import package_file

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / "src" / "touchsdf_bringup" / "launch"
SHIPPED_BAG = ROOT / "bags" / "mug_1003_20touches"
SIM = ("touchsdf_sim", "sim_node")
PERCEPTION = ("touchsdf_perception", "perception_node")
RECON = ("touchsdf_recon", "recon_node")
BRIDGE = ("touchsdf_perception", "tactile_bridge")
MISSING = "<not set>"


# ------------------------------------------------------------------------ the two sides' model
@dataclass
class Process:
    """One node as started: where, and its parameter files and values in the order they apply
    (a later source wins)."""

    package: str
    executable: str
    namespace: str
    sources: list[Path | dict[str, Any]] = field(default_factory=list)

    @property
    def params_files(self) -> list[Path]:
        return [source for source in self.sources if isinstance(source, Path)]

    @property
    def overrides(self) -> dict[str, Any]:
        return {k: v for source in self.sources if isinstance(source, dict)
                for k, v in source.items()}

    def parameters(self) -> dict[str, Any]:
        """What the node runs with: its declared defaults, then each source in order."""
        values = declared_defaults(self.package, self.executable)
        for source in self.sources:
            values.update(parameter_file(source) if isinstance(source, Path) else source)
        if (self.package, self.executable) == RECON and values.get("placement") == "":
            values["placement"] = recon_config_placement()  # recon_node: '' = the config's
        return values


@dataclass
class Launched:
    """What a launch file starts: nodes by (package, executable), and plain commands."""

    nodes: dict[tuple[str, str], Process]
    commands: list[list[str]]
    args: dict[str, str | None]  # declared launch arguments and their defaults


SUBSTITUTION = re.compile(r"\$\((var|find-pkg-share|eval) ([^$()]*)\)")  # innermost first
WORD = re.compile(r"(?:\$\([^()]*\)|[^\s$])+")  # a command word: text and $(...) without blanks


def substitute(text: str, args: dict[str, str]) -> str:
    """Resolve $(var), $(find-pkg-share) and $(eval) as the launch frontend does."""
    while match := SUBSTITUTION.search(text):
        kind, body = match.group(1), match.group(2).strip()
        if kind == "var":
            assert body in args, f"$(var {body}): no such launch argument (have {sorted(args)})"
            value = args[body]
        elif kind == "find-pkg-share":
            value = get_package_share_directory(body)
        else:
            value = str(eval(body.strip('"'), {"__builtins__": {}}))  # the files are ours
        text = text[:match.start()] + value + text[match.end():]
    assert "$(" not in text, f"{text!r}: a substitution this test's launch model does not know"
    return text


def truthy(text: str) -> bool:
    """A launch `if:` condition's value (IfCondition accepts true/false and 1/0)."""
    assert text.lower() in ("true", "false", "1", "0"), f"condition {text!r} is not a boolean"
    return text.lower() in ("true", "1")


def evaluate_launch(path: Path, **given: str) -> Launched:
    """Evaluate a YAML launch file for the launch arguments given (name:=value)."""
    items = yaml.safe_load(path.read_text())["launch"]
    declared = {item["arg"]["name"]: item["arg"].get("default") for item in items if "arg" in item}
    unknown = set(given) - set(declared)
    assert not unknown, f"{path.name} declares no launch argument(s) {sorted(unknown)}"
    args = {**{k: v for k, v in declared.items() if v is not None}, **given}
    missing = [k for k, v in declared.items() if v is None and k not in given]
    if missing:
        raise ValueError(f"{path.name}: required launch argument(s) {missing} not given")
    args = {k: substitute(str(v), args) for k, v in args.items()}  # defaults may substitute
    nodes: dict[tuple[str, str], Process] = {}
    commands: list[list[str]] = []

    def walk(entries: list[dict], namespace: list[str]) -> None:
        namespace = list(namespace)
        for entry in entries:
            (tag, body), = entry.items()
            if tag == "arg":
                continue
            if tag == "push_ros_namespace":
                namespace.append(body["namespace"].strip("/"))
            elif tag == "group":
                walk(body, namespace)
            elif tag == "executable":
                assert set(body) <= {"cmd", "output"}, f"{path.name}: executable keys {set(body)}"
                # words split at the template's blanks; a substitution stays one word
                commands.append([substitute(word, args) for word in WORD.findall(body["cmd"])])
            elif tag == "node":
                assert set(body) <= {"pkg", "exec", "param", "if"}, (
                    f"{path.name}: node keys {sorted(body)} beyond this test's launch model "
                    "(bringup sets no node names, remappings or other options)")
                if "if" in body and not truthy(substitute(body["if"], args)):
                    continue
                process = Process(body["pkg"], body["exec"], "/" + "/".join(namespace))
                for param in body.get("param", []):  # launch_ros applies them in this order
                    if "from" in param:
                        process.sources.append(Path(substitute(param["from"], args)))
                    else:
                        value = param["value"]  # launch_ros reads substituted text as YAML
                        process.sources.append({param["name"]: yaml.safe_load(
                            substitute(value, args)) if isinstance(value, str) else value})
                key = (process.package, process.executable)
                assert key not in nodes, f"{path.name} starts {key} twice"
                nodes[key] = process
            else:
                raise AssertionError(f"{path.name}: `{tag}` is beyond this test's launch model")

    walk(items, [])
    return Launched(nodes, commands, declared)


def bringup_processes(options: list[str], output: Path) -> dict[tuple[str, str], Process]:
    """The node command lines bringup runs for these options, read back like rcl reads them."""
    args = bringup.parse_args(options)
    found: dict[tuple[str, str], Process] = {}
    for spec in bringup.graph_specs(args, output):
        argv = spec.argv()
        key = (spec.package, spec.executable)
        ros2_run = ROOT / "install" / spec.package / "lib" / spec.package / spec.executable
        assert Path(argv[0]) == ros2_run, f"{key}: runs {argv[0]}, not {ros2_run} (ros2 run's)"
        if spec.is_tool:
            found[key] = Process(*key, namespace=spec.namespace, sources=[{"argv": argv[1:]}])
            continue
        assert argv[1] == "--ros-args", f"{key}: node arguments before --ros-args: {argv}"
        process, files, overrides = Process(*key, namespace=""), [], {}
        rest = argv[2:]
        while rest:
            flag, value, rest = rest[0], rest[1], rest[2:]
            if flag == "-r":
                name, _, target = value.partition(":=")
                assert name == "__ns", f"{key}: remaps {value} (launch files remap nothing)"
                process.namespace = target
            elif flag == "--params-file":
                files.append(Path(value))
            elif flag == "-p":
                name, _, text = value.partition(":=")
                overrides[name] = yaml.safe_load(text)  # rcl parses -p values as YAML
            else:
                raise AssertionError(f"{key}: unexpected ROS argument {flag} in {argv}")
        process.sources = [*files, overrides]  # rcl: every -p wins over every parameter file
        found[key] = process
    return found


def declared_defaults(package: str, executable: str) -> dict[str, Any]:
    """The defaults the executable's node declares (read from its source, not run)."""
    (entry,) = [e for e in entry_points(group="console_scripts")
                if e.name == executable and e.value.startswith(package + ".")]
    module = entry.load().module  # executables.py's entry_point names the node's module
    spec = importlib.util.find_spec(module)
    assert spec is not None and spec.origin, f"{entry.value}: module {module} not found"
    tree = ast.parse(Path(spec.origin).read_text())
    aliases = {t.id for node in ast.walk(tree) if isinstance(node, ast.Assign)
               and isinstance(node.value, ast.Attribute) and node.value.attr == "declare_parameter"
               for t in node.targets if isinstance(t, ast.Name)}  # p = self.declare_parameter
    defaults: dict[str, Any] = {}
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Call) and len(node.args) >= 2):
            continue
        func = node.func
        declares = (isinstance(func, ast.Attribute) and func.attr == "declare_parameter") or (
            isinstance(func, ast.Name) and func.id in aliases)
        if declares and isinstance(node.args[0], ast.Constant):
            defaults[node.args[0].value] = constant_value(node.args[1])
    assert defaults, f"{spec.origin}: found no declare_parameter calls"
    return defaults


def constant_value(expression: ast.expr) -> Any:
    """A default's value: a literal, or arithmetic on literals (0.005 / 255.0); anything that
    names something is kept as its source text in <>, which shows in a failing comparison."""
    if any(isinstance(n, (ast.Name, ast.Attribute, ast.Call)) for n in ast.walk(expression)):
        return f"<{ast.unparse(expression)}>"
    return eval(compile(ast.Expression(expression), "<default>", "eval"), {"__builtins__": {}})


def parameter_file(path: Path) -> dict[str, Any]:
    data = yaml.safe_load(path.read_text())
    assert set(data) == {"/**"} and set(data["/**"]) == {"ros__parameters"}, (
        f"{path}: not a `/**: ros__parameters:` file (this test applies no node-name sections)")
    return data["/**"]["ros__parameters"]


def recon_config_placement() -> str:
    config = yaml.safe_load(package_file("touchsdf_recon", "config", "recon.yaml").read_text())
    return config["placement"]["mode"]


def assert_same_nodes(launched: dict[tuple[str, str], Process],
                      started: dict[tuple[str, str], Process], what: str,
                      except_params: dict[tuple[str, str], dict[str, tuple[Any, Any]]] | None = None
                      ) -> None:
    """Same nodes, namespaces and effective parameters; except_params: {node: {name: (launch's,
    bringup's)}} for the deliberate differences, each checked to be exactly that."""
    assert set(launched) == set(started), (
        f"{what}: the launch file starts {sorted(launched)}, bringup {sorted(started)}")
    for key, process in launched.items():
        other = started[key]
        assert process.namespace == other.namespace == "/touchsdf", (
            f"{what}: {key} in namespace {process.namespace!r} (launch) / {other.namespace!r}")
        assert [p.resolve() for p in process.params_files] == [
            p.resolve() for p in other.params_files], (
            f"{what}: {key} parameter files {process.params_files} (launch) vs "
            f"{other.params_files} (bringup)")
        ours, theirs = process.parameters(), other.parameters()
        expected = (except_params or {}).get(key, {})
        for name, (want_ours, want_theirs) in expected.items():
            got = (ours.get(name, MISSING), theirs.get(name, MISSING))
            assert got == (want_ours, want_theirs), (
                f"{what}: {key} {name} is {got} (launch, bringup), expected "
                f"{(want_ours, want_theirs)}")
        diff = {name: (ours.get(name, MISSING), theirs.get(name, MISSING))
                for name in ours.keys() | theirs.keys()
                if name not in expected and ours.get(name, MISSING) != theirs.get(name, MISSING)}
        assert not diff, f"{what}: {key} parameters differ, name: (launch, bringup): {diff}"


# ------------------------------------------------------------------------ live.launch.yaml
# each live launch argument and the bringup option that does the same
LIVE_ARGS = {"object": "--object", "num_touches": "--touches", "rate_hz": "--rate",
             "seed": "--seed", "placement": "--placement", "placement_error": "--placement-error",
             "strategy": "--strategy", "output": "--driver-style"}
# (launch arguments, bringup options, parameters they must give): every argument overridden once
LIVE_CASES = {
    "defaults": ({}, [], {SIM: {"object": bringup.DEFAULT_OBJECT, "num_touches": 20,
                                "rate_hz": 2.0, "seed": 0, "strategy": "random",
                                "output": "contact", "placement": "known"},
                          RECON: {"placement": "known"}}),
    "session": ({"object": "bottle:1001", "num_touches": "7", "rate_hz": "3.5", "seed": "4"},
                ["--object", "bottle:1001", "--touches", "7", "--rate", "3.5", "--seed", "4"],
                {SIM: {"object": "bottle:1001", "num_touches": 7, "rate_hz": 3.5, "seed": 4}}),
    "active": ({"strategy": "active"}, ["--strategy", "active"], {SIM: {"strategy": "active"}}),
    "estimate": ({"placement": "estimate", "placement_error": "0.01,0.1,30,5"},
                 ["--placement", "estimate", "--placement-error", "0.01,0.1,30,5"],
                 {SIM: {"placement": "estimate", "placement_error": "0.01,0.1,30,5"},
                  RECON: {"placement": "estimate"}}),
    "driver": ({"output": "driver"}, ["--driver-style"], {SIM: {"output": "driver"}}),
}


def test_every_live_launch_argument_has_a_bringup_option():
    declared = evaluate_launch(LAUNCH / "live.launch.yaml").args
    assert set(declared) == set(LIVE_ARGS), (
        f"live.launch.yaml's arguments {sorted(declared)} vs the ones this test maps to bringup "
        f"options {sorted(LIVE_ARGS)}")
    covered = {name for launch_args, _, _ in LIVE_CASES.values() for name in launch_args}
    assert covered == set(LIVE_ARGS), f"no case overrides {sorted(set(LIVE_ARGS) - covered)}"
    for case, (launch_args, options, _) in LIVE_CASES.items():
        assert sorted(LIVE_ARGS[name] for name in launch_args) == sorted(
            o for o in options if o.startswith("--")), f"case {case}: arguments vs options"


@pytest.mark.parametrize("case", LIVE_CASES)
def test_live_launch_configures_the_nodes_as_bringup_does(tmp_path, case):
    """Same nodes, files and effective parameters for matching arguments and options; each
    argument reaches its node's parameter (beyond the parameter file's value)."""
    launch_args, options, expected = LIVE_CASES[case]
    launched = evaluate_launch(LAUNCH / "live.launch.yaml", **launch_args).nodes
    started = bringup_processes([*options, "--no-record"], tmp_path)
    estimate = "--placement" in options
    assert_same_nodes(launched, started, f"live {case}", except_params={
        # bringup scores the session itself, so sim writes the truth there; a launched graph
        # has no evaluator
        SIM: {"truth_file": ("", str(tmp_path / "truth.json"))} if estimate else {}})
    for key, params in expected.items():
        got = launched[key].parameters()
        for name, value in params.items():
            assert got[name] == value, f"live {case}: {key} {name} is {got[name]!r}, not {value!r}"
    assert (BRIDGE in launched) == ("--driver-style" in options), (
        f"live {case}: the bridge must run exactly when sim publishes driver-style streams")


def test_bringup_adds_only_its_recorder_to_the_launched_graph(tmp_path):
    """Recording (bringup's default) adds bag_record, and sim then waits for two subscribers."""
    started = bringup_processes([], tmp_path)
    recorder = started.pop(("touchsdf_bringup", "bag_record"))
    assert recorder.overrides["argv"][:2] == ["--output", str(tmp_path / "bag")], recorder
    launched = evaluate_launch(LAUNCH / "live.launch.yaml").nodes
    assert_same_nodes(launched, started, "live with recording",
                      except_params={SIM: {"wait_for_subscribers": (1, 2)}})


# ------------------------------------------------------------------------ sensor.launch.yaml
def test_sensor_launch_runs_the_bridge_perception_and_recon_as_bringup_driver_style(tmp_path):
    live = bringup_processes(["--driver-style", "--no-record"], tmp_path)
    del live[SIM]
    assert_same_nodes(evaluate_launch(LAUNCH / "sensor.launch.yaml").nodes, live, "sensor")
    estimate = bringup_processes(["--driver-style", "--no-record", "--placement", "estimate"],
                                 tmp_path)
    del estimate[SIM]
    launched = evaluate_launch(LAUNCH / "sensor.launch.yaml", placement="estimate").nodes
    assert_same_nodes(launched, estimate, "sensor placement:=estimate")
    assert launched[RECON].parameters()["placement"] == "estimate"


def test_sensor_launch_bridge_params_replace_the_shipped_bridge_file(tmp_path):
    shipped = package_file("touchsdf_bringup", "config", "bridge.yaml")
    data = yaml.safe_load(shipped.read_text())
    data["/**"]["ros__parameters"]["emit"] = "every"
    mine = tmp_path / "my_bridge.yaml"
    mine.write_text(yaml.safe_dump(data))
    bridge = evaluate_launch(LAUNCH / "sensor.launch.yaml", bridge_params=str(mine)).nodes[BRIDGE]
    assert bridge.params_files == [mine], bridge.params_files
    assert bridge.parameters()["emit"] == "every", "bridge_params:= did not reach the bridge"
    default = evaluate_launch(LAUNCH / "sensor.launch.yaml").nodes[BRIDGE]
    assert default.parameters()["emit"] == parameter_file(shipped)["emit"] != "every"


# ------------------------------------------------------------------------ replay.launch.yaml
def replay_command(**given: str) -> tuple[Launched, list[str], dict[str, list[str]]]:
    """The replay launch, its one command (ros2 bag play BAG ...) and that command's options."""
    launched = evaluate_launch(LAUNCH / "replay.launch.yaml", **given)
    assert len(launched.commands) == 1, launched.commands
    (command,) = launched.commands
    assert command[:3] == ["ros2", "bag", "play"], f"replay runs {command}, not ros2 bag play"
    options: dict[str, list[str]] = {}
    for word in command[4:]:
        if word.startswith("--"):
            options[word] = []
        else:
            assert options, f"{command}: {word!r} before any option"
            options[list(options)[-1]].append(word)
    return launched, command, options


def test_replay_launch_runs_perception_and_recon_as_bringup_does_without_session_store(tmp_path):
    """The bag is the durable record: recon keeps no session store, else as bringup's."""
    launched, _, _ = replay_command(bag=str(SHIPPED_BAG))
    live = bringup_processes(["--no-record"], tmp_path)
    assert_same_nodes(launched.nodes, {k: live[k] for k in (PERCEPTION, RECON)}, "replay",
                      except_params={RECON: {"session_store": (False, True)}})


def test_replay_launch_plays_the_bag_given_at_the_rate_given():
    with pytest.raises(ValueError, match="bag"):
        evaluate_launch(LAUNCH / "replay.launch.yaml")  # the bag has no default
    _, command, options = replay_command(bag="/data/my_bag", rate="0.25")
    assert command[3] == "/data/my_bag", f"played {command[3]!r}, not the bag given"
    assert options.get("--rate") == ["0.25"], f"rate:= does not reach --rate: {command}"
    assert set(options) == {"--rate", "--topics"}, f"unexpected options in {command}"
    _, _, default = replay_command(bag="b")
    assert default["--rate"] == ["1.0"], "replay must default to recorded speed"


def test_replay_plays_every_input_of_its_nodes_that_they_do_not_produce():
    """Perception consumes tactile, recon consumes object and local_surface (perception's)."""
    _, _, options = replay_command(bag=str(SHIPPED_BAG))
    played = set(options["--topics"])
    consumed = {f"{topics.NAMESPACE}/{name}" for name in (topics.TACTILE, topics.OBJECT,
                                                           topics.LOCAL_SURFACE)}
    produced = {f"{topics.NAMESPACE}/{topics.LOCAL_SURFACE}"}
    assert played == consumed - produced, (
        f"replay plays {sorted(played)}; its nodes need {sorted(consumed - produced)}")
    from touchsdf_bringup.bags import bag_topics

    counts = {t.name: t.count for t in bag_topics(SHIPPED_BAG)}
    assert all(counts.get(name, 0) > 0 for name in played), (
        f"the shipped bag (the launch file's example) lacks messages on some of {sorted(played)}:"
        f" {counts}")


@pytest.mark.integration
def test_replay_launch_nodes_subscribe_to_what_the_bag_play_command_plays(ros_graph):
    """Started as the launch file configures them, perception and recon subscribe to every played
    topic, and whatever else they subscribe to in /touchsdf they publish themselves; bag_play
    (`ros2 bag play` here) accepts the command's arguments and plays the bag's messages."""
    launched, command, options = replay_command(bag=str(SHIPPED_BAG), rate="4")
    nodes = []
    for process in launched.nodes.values():
        params_file, *_ = process.sources  # the file first: -p values win as they do in launch
        assert isinstance(params_file, Path) and process.params_files == [params_file], process
        nodes.append(ros_graph.start(process.package, process.executable,
                                     namespace=process.namespace, params_file=params_file,
                                     params=process.overrides))
    node = ros_graph.node

    def graph() -> tuple[set[str], set[str]]:
        subscribed, published = set(), set()
        for name in ("perception_node", "recon_node"):
            for topic, _ in node.get_subscriber_names_and_types_by_node(name, "/touchsdf"):
                subscribed.add(topic)
            for topic, _ in node.get_publisher_names_and_types_by_node(name, "/touchsdf"):
                published.add(topic)
        return subscribed, published

    def both_up() -> bool:
        try:
            subscribed, published = graph()
        except Exception:  # noqa: BLE001 - a node not discovered yet
            return False
        return {"/touchsdf/tactile", "/touchsdf/local_surface"} <= subscribed and \
            "/touchsdf/reconstruction" in published

    ros_graph.wait_until(both_up, 120, "perception_node and recon_node to subscribe and publish")
    subscribed, published = graph()
    inputs = {t for t in subscribed if t.startswith(topics.NAMESPACE + "/")} - published
    assert set(options["--topics"]) == inputs, (
        f"the replay command plays {options['--topics']}; its nodes take {sorted(inputs)} "
        f"from outside (subscribed {sorted(subscribed)}, published {sorted(published)})")
    from touchsdf_msgs.msg import LocalSurface

    patches = ros_graph.collector("/touchsdf/local_surface", LocalSurface,
                                  topics.LOCAL_SURFACE_QOS)
    play = ros_graph.start("touchsdf_bringup", "bag_play", *command[3:], expect_exit=True)
    assert play.popen.wait(120) == 0, f"bag_play {shlex.join(command[3:])} failed\n" \
        + play.log_text()
    from touchsdf_bringup.bags import bag_topics

    counts = {t.name: t.count for t in bag_topics(SHIPPED_BAG)}
    log = play.log_text()
    assert f"played {sum(counts[t] for t in options['--topics'])} message(s)" in log, log
    patches.wait_for(counts["/touchsdf/tactile"], timeout_s=180)
    for proc in nodes:  # their clean stop is test_shutdown's; recon would finish its fit first
        proc.kill()


def test_parameter_files_exist_and_are_ros_parameter_files():
    for name in ("sim.yaml", "perception.yaml", "recon.yaml", "bridge.yaml"):
        assert parameter_file(package_file("touchsdf_bringup", "config", name)), f"{name} empty"
