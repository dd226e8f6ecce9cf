"""The import layers of ARCHITECTURE.md hold: no circle, no arrow from a lower layer up, no ROS in the core.

An ``ast`` walk over every module of the package (imports inside functions and ``TYPE_CHECKING``
blocks count too: they are arrows a reader has to follow all the same).  ``from pkg import sub``
counts as an import of ``pkg.sub`` when ``sub`` is a module, so a package's ``__init__`` re-exporting
its submodules is not a circle.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "dpm_ros"

#: the layers, lowest first (ARCHITECTURE.md).  A package imports only from its own layer's earlier
#: entries and lower layers; ``<root>`` are the top-level modules (``dpm_ros/*.py``).
LAYERS: list[tuple[str, list[str]]] = [
    ("base", ["<root>"]),
    ("core", ["track", "vehicle", "control", "bag", "data", "models", "mppi", "driving", "evaluation"]),
    ("nodes", ["nodes"]),
    ("graph", ["graph"]),
    ("apps", ["experiments", "faults", "soak"]),
    ("cli", ["cli"]),
]
#: top-level imports that make a module depend on ROS (the core and base run without them)
ROS_MODULES = ("rclpy", "rosidl_runtime_py", "rosidl_parser", "rosbag2_py", "launch", "launch_ros", "ros2cli",
               "builtin_interfaces", "std_msgs", "geometry_msgs", "nav_msgs", "sensor_msgs", "diagnostic_msgs",
               "visualization_msgs", "rcl_interfaces", "lifecycle_msgs", "tf2_ros", "tf2_msgs")


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def module_imports(root: Path = ROOT) -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """(package-internal edges module → modules, external top-level names each module imports)."""
    modules = {_module_name(p, root): p for p in root.rglob("*.py")}
    name = root.name
    edges: dict[str, set[str]] = defaultdict(set)
    external: dict[str, set[str]] = defaultdict(set)
    for mod, path in modules.items():
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                subs = [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in modules]
                targets = subs + ([target] if len(subs) < len(node.names) else [])
            else:
                continue
            for t in targets:
                if t.split(".")[0] != name:
                    external[mod].add(t.split(".")[0])
                    continue
                while t not in modules and "." in t:      # `import a.b.c` of a name inside a module
                    t = t.rpartition(".")[0]
                if t in modules and t != mod:
                    edges[mod].add(t)
    for mod in modules:
        edges.setdefault(mod, set())
    return dict(edges), dict(external)


def package_of(mod: str, edges: dict[str, set[str]]) -> str:
    """The top-level package a module belongs to (``<root>`` for ``dpm_ros/*.py``)."""
    parts = mod.split(".")
    is_package = len(parts) == 2 and any(m.startswith(mod + ".") for m in edges)
    return parts[1] if len(parts) > 2 or is_package else "<root>"


def _rank() -> dict[str, tuple[int, int]]:
    return {pkg: (layer, i) for layer, (_, pkgs) in enumerate(LAYERS) for i, pkg in enumerate(pkgs)}


def circles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = 0
    for start in sorted(edges):
        if start in index:
            continue
        work = [(start, iter(sorted(edges[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on.add(start)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(edges.get(w, ())))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def upward_imports(edges: dict[str, set[str]]) -> list[str]:
    """Every import whose target's package sits later in LAYERS than the importer's package."""
    rank = _rank()
    bad = []
    for mod, targets in sorted(edges.items()):
        src = package_of(mod, edges)
        for t in sorted(targets):
            dst = package_of(t, edges)
            if dst == src:
                continue
            if src not in rank or dst not in rank:
                bad.append(f"{mod} -> {t}: package {src if src not in rank else dst!r} is in no layer")
            elif rank[dst] > rank[src]:
                bad.append(f"{mod} -> {t} ({LAYERS[rank[src][0]][0]}/{src} imports {LAYERS[rank[dst][0]][0]}/{dst})")
    return bad


@pytest.fixture(scope="module")
def graph():
    return module_imports(ROOT)


def test_no_import_circle(graph):
    found = circles(graph[0])
    assert not found, "import circles: " + "; ".join(" <-> ".join(c) for c in found)


def test_no_import_runs_up_the_layers(graph):
    bad = upward_imports(graph[0])
    assert not bad, "imports against ARCHITECTURE.md's layers:\n" + "\n".join(bad)


def test_base_and_core_import_no_ros(graph):
    rank = _rank()
    core_layer = rank["evaluation"][0]
    bad = [f"{mod} imports {ext}" for mod, names in sorted(graph[1].items()) for ext in sorted(names)
           if rank.get(package_of(mod, graph[0]), (99,))[0] <= core_layer and (ext in ROS_MODULES or ext.endswith("_msgs"))]
    assert not bad, "the ROS-free core imports ROS: " + "; ".join(bad)


def test_every_package_is_in_a_layer_and_architecture_md_names_them():
    packages = {p.name for p in ROOT.iterdir() if (p / "__init__.py").is_file()}
    named = {pkg for _, pkgs in LAYERS for pkg in pkgs} - {"<root>"}
    assert packages == named, f"packages without a layer: {sorted(packages - named)}; gone: {sorted(named - packages)}"
    text = (ROOT.parent / "ARCHITECTURE.md").read_text(encoding="utf-8")
    missing = [pkg for pkg in sorted(named) if f"`{pkg}/`" not in text]
    assert not missing, f"ARCHITECTURE.md does not name {missing}"


def test_the_walk_sees_circles_and_upward_imports(tmp_path):
    """The checks can fail: a package with a circle through a function-level import and an arrow up."""
    pkg = tmp_path / "dpm_ros"
    for sub in ("vehicle", "models", "nodes"):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "vehicle" / "a.py").write_text("def f():\n    from dpm_ros.models import b\n")
    (pkg / "models" / "b.py").write_text("from ..vehicle import a\nimport dpm_ros.nodes.n\n")
    (pkg / "nodes" / "n.py").write_text("import rclpy\n")
    edges, _ = module_imports(pkg)
    assert circles(edges) == [["dpm_ros.models.b", "dpm_ros.vehicle.a"]]
    up = upward_imports(edges)
    assert any("dpm_ros.models.b -> dpm_ros.nodes.n" in line for line in up)
    assert any("dpm_ros.vehicle.a -> dpm_ros.models.b" in line for line in up)
