"""docs/architecture.md's package table agrees with the code under src/.

The table ("## Packages") says, per package, which touchsdf_* packages it depends on and which
modules are its rclpy-free core. Both are read from the imports of every .py under src/ (ast, so
nothing is imported): lazy imports inside functions count, since calling the code needs them.
"""

from __future__ import annotations

import ast
import re
from collections import defaultdict
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
DOC = ROOT / "docs" / "architecture.md"
INTERFACES = "touchsdf_msgs"  # the rosidl-generated Python package of touchsdf_msgs


@cache
def python_packages() -> dict[str, Path]:
    """Importable top-level name -> its folder, for every Python package under src/<package>/."""
    return {d.name: d for pkg in sorted(SRC.iterdir()) if (pkg / "package.xml").is_file()
            for d in sorted(pkg.iterdir()) if (d / "__init__.py").is_file()}


def owner(top: str) -> str | None:
    """The ROS package (src/ folder) that provides an importable top-level name, if ours."""
    if top == INTERFACES:
        return INTERFACES
    folder = python_packages().get(top)
    return folder.parent.name if folder else None


def imports_of(path: Path) -> list[tuple[str, int]]:
    """Every absolute import in a file (module-level and lazy): (dotted name, line)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.module, node.lineno))
            out += [(f"{node.module}.{a.name}", node.lineno) for a in node.names]
    return out


def package_imports() -> dict[str, dict[str, str]]:
    """package -> {touchsdf_* package it imports: an example 'file:line'}."""
    found: dict[str, dict[str, str]] = defaultdict(dict)
    for pkg in sorted(p for p in SRC.iterdir() if (p / "package.xml").is_file()):
        found[pkg.name]  # a package that imports none of the others is listed too
        for path in sorted(pkg.rglob("*.py")):
            for name, line in imports_of(path):
                dep = owner(name.split(".")[0])
                if dep and dep != pkg.name:
                    found[pkg.name].setdefault(dep, f"{path.relative_to(ROOT)}:{line}")
    return found


def _strip_parentheses(text: str) -> str:
    out, depth = [], 0
    for ch in text:
        depth += ch == "("
        if depth == 0:
            out.append(ch)
        depth -= ch == ")" and depth > 0
    return "".join(out)


@cache
def package_table() -> dict[str, dict[str, list[str]]]:
    """package -> {"depends on": [...], "core": [module names], "adapter": [...]} from the doc."""
    lines = DOC.read_text().splitlines()
    start = next((i for i, line in enumerate(lines)
                  if line.startswith("| package |") and "depends on" in line), None)
    assert start is not None, f"{DOC.name}: no package table with a 'depends on' column"
    header = [c.strip() for c in lines[start].strip("|").split("|")]
    column = {name: next(i for i, h in enumerate(header) if h.startswith(prefix))
              for name, prefix in (("depends on", "depends on"), ("core", "core"),
                                   ("adapter", "node adapter"))}
    table = {}
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        names = {k: re.findall(r"`([\w.]+)`", _strip_parentheses(cells[i]))
                 for k, i in column.items()}
        names["depends on"] = re.findall(r"touchsdf_\w+", cells[column["depends on"]])
        table[cells[0]] = names
    return table


def test_the_table_lists_every_package_under_src() -> None:
    packages = {p.name for p in SRC.iterdir() if (p / "package.xml").is_file()}
    assert set(package_table()) == packages, (
        f"{DOC.name}'s package table lists {sorted(package_table())}, src/ has {sorted(packages)}")


def test_the_table_dependencies_are_the_imports() -> None:
    actual = package_imports()
    problems = []
    for pkg, row in package_table().items():
        said, used = set(row["depends on"]), set(actual.get(pkg, {}))
        for dep in sorted(used - said):
            problems.append(f"{pkg} imports {dep} ({actual[pkg][dep]}), the table does not say so")
        for dep in sorted(said - used):
            problems.append(f"{pkg}: the table says it depends on {dep}; nothing in it imports it")
    assert not problems, "docs/architecture.md's 'depends on' column is wrong:\n" + "\n".join(
        problems)


def test_the_dependencies_point_one_way() -> None:
    """No cycle between packages (the layering architecture.md describes)."""
    graph = {pkg: set(deps) for pkg, deps in package_imports().items()}
    done: set[str] = set()

    def visit(pkg: str, path: tuple[str, ...]) -> None:
        assert pkg not in path, "import cycle: " + " -> ".join((*path, pkg))
        if pkg not in done:
            for dep in sorted(graph.get(pkg, ())):
                visit(dep, (*path, pkg))
            done.add(pkg)

    for pkg in sorted(graph):
        visit(pkg, ())


def module_file(package: str, name: str) -> Path | None:
    """The file of a module the table names in a package (`a.b`, or `module.function`)."""
    folders = [d for d in python_packages().values() if d.parent.name == package]
    parts = name.split(".")
    for folder in folders:
        rel = parts[1:] if parts[0] == folder.name else parts
        for n in range(len(rel), 0, -1):  # `reconstruct_object.run` names a function in a module
            base = folder.joinpath(*rel[:n])
            for candidate in (base.with_suffix(".py"), base / "__init__.py"):
                if candidate.is_file():
                    return candidate
    return None


def _rclpy_path(path: Path, seen: dict[Path, list[str] | None]) -> list[str] | None:
    """A chain of imports from path to rclpy (module-level or lazy), or None."""
    if path in seen:
        return seen[path]
    seen[path] = None  # cycles end here
    for name, line in imports_of(path):
        top = name.split(".")[0]
        here = f"{path.relative_to(ROOT)}:{line} imports {name}"
        if top == "rclpy":
            seen[path] = [here]
            return seen[path]
        folder = python_packages().get(top)
        if folder is None:
            continue
        target = module_file(folder.parent.name, name)
        parents = [folder / "__init__.py"] if target != folder / "__init__.py" else []
        for dep in [*parents, *([target] if target else [])]:
            chain = _rclpy_path(dep, seen)
            if chain is not None:
                seen[path] = [here, *chain]
                return seen[path]
    return None


def test_the_core_modules_of_the_table_exist_and_need_no_rclpy() -> None:
    problems = []
    seen: dict[Path, list[str] | None] = {}
    for pkg, row in package_table().items():
        for name in row["core"]:
            path = module_file(pkg, name)
            if path is None:
                problems.append(f"{pkg}: the table's core module `{name}` does not exist")
                continue
            chain = _rclpy_path(path, seen)
            if chain:
                problems.append(f"{pkg}: `{name}` is in the 'core (no rclpy)' column but needs "
                                "rclpy:\n    " + "\n    ".join(chain))
    assert not problems, "docs/architecture.md's package table:\n" + "\n".join(problems)
