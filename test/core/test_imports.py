"""The package's layout, read from the source with ``ast`` (nothing is imported): imports run one
way, core -> node side -> bench, no module imports itself back through others, none imports
another's private name, and none is over 500 lines.

- ``pso_ik_ros/core``: the solver; it imports nothing of pso_ik_ros outside core;
- the node side (``pso_ik_ros/*.py``: node, params, conversions, markers, launching, demo,
  urdf_cli): imports core, never ``pso_ik_ros.bench``;
- ``pso_ik_ros/bench``: every benchmark, and only benchmarks; it may import both.

Every import counts: at the top, inside functions, under ``if``/``try``; relative ones are
resolved. ``from X import name`` is an edge to ``X.name`` when that is a module, else to ``X``.
"""
from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = "pso_ik_ros"
ROOT = Path(__file__).resolve().parents[2] / PACKAGE
# The benchmark modules that once lived at the top of the package (now under bench/).
OLD_BENCH_MODULES = ("bench.py", "peers.py", "stress.py", "path_bench.py", "latency.py")
BENCH_WORDS = ("bench", "stress", "latency", "peer")


def module_files(root: Path = ROOT, package: str = PACKAGE) -> dict[str, Path]:
    """Dotted module name -> file, for every .py file under ``root`` (a package ``package``)."""
    modules = {}
    for path in sorted(root.rglob("*.py")):
        parts = [package, *path.relative_to(root).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    return modules


def _resolve(importer: str, is_package: bool, level: int, module: str | None) -> str:
    """The absolute name of ``from <level dots><module> import ...`` in ``importer``."""
    if level == 0:
        return module or ""
    base = importer.split(".")
    if not is_package:
        base = base[:-1]                     # a module's package; a package is its own
    if level > 1:
        base = base[:-(level - 1)]
    return ".".join(base + ([module] if module else []))


def import_graph(modules: dict[str, Path], package: str = PACKAGE) -> dict[str, set[str]]:
    """Importer -> the package's modules it imports (anywhere in its body)."""
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        is_package = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            targets = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(name, is_package, node.level, node.module)
                for alias in node.names:
                    sub = f"{base}.{alias.name}"
                    targets.append(sub if sub in modules else base)
            for target in targets:
                if target != package and not target.startswith(package + "."):
                    continue                 # not ours: numpy, rclpy, the standard library
                while target not in modules and "." in target:
                    target = target.rsplit(".", 1)[0]   # import a.b.c of a name c -> a.b
                if target in modules and target != name:
                    graph[name].add(target)
    return graph


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (a -> b -> ... -> a) per strongly connected component that has one."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[set[str]] = []

    def strongconnect(v: str) -> None:      # Tarjan; the package is small, recursion is fine
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                strongconnect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(component)

    for v in sorted(graph):
        if v not in index:
            strongconnect(v)
    cycles = []
    for component in components:             # walk inside the component back to its start
        start = min(component)
        path, seen = [start], {start}
        while True:
            nxt = sorted(w for w in graph[path[-1]] if w in component)
            back = [w for w in nxt if w == start]
            if back:
                cycles.append(path + [start])
                break
            step = next((w for w in nxt if w not in seen), None)
            if step is None:                 # dead end for this greedy walk: shortest path
                cycles.append(_shortest_cycle(graph, component, start))
                break
            path.append(step)
            seen.add(step)
    return cycles


def _shortest_cycle(graph, component, start) -> list[str]:
    previous = {start: None}
    queue = [start]
    for v in queue:
        for w in sorted(graph[v] & component):
            if w == start:
                path = [v]
                while previous[path[-1]] is not None:
                    path.append(previous[path[-1]])
                return [*reversed(path), start]
            if w not in previous:
                previous[w] = v
                queue.append(w)
    return [start]


def _in(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


CORE, BENCH = f"{PACKAGE}.core", f"{PACKAGE}.bench"


def test_no_import_cycle():
    cycles = find_cycles(import_graph(module_files()))
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_core_imports_only_core():
    graph = import_graph(module_files())
    bad = sorted(f"{a} imports {b}" for a, targets in graph.items() if _in(a, CORE)
                 for b in targets if not _in(b, CORE))
    assert not bad, "pso_ik_ros.core must import nothing of pso_ik_ros outside core:\n" + \
        "\n".join(bad)


def test_nothing_outside_bench_imports_bench():
    graph = import_graph(module_files())
    bad = sorted(f"{a} imports {b}" for a, targets in graph.items() if not _in(a, BENCH)
                 for b in targets if _in(b, BENCH))
    assert not bad, "only pso_ik_ros.bench may import pso_ik_ros.bench:\n" + "\n".join(bad)


def test_benchmarks_live_in_bench():
    old = [name for name in OLD_BENCH_MODULES if (ROOT / name).is_file()]
    assert not old, f"benchmark modules outside pso_ik_ros/bench/: {old}"
    stray = sorted(name for name in module_files() if not _in(name, BENCH)
                   and any(word in name.rsplit(".", 1)[-1] for word in BENCH_WORDS))
    assert not stray, f"modules named like benchmarks outside pso_ik_ros/bench/: {stray}"
    assert (ROOT / "bench" / "__init__.py").is_file()


def test_the_checks_see_a_cycle_through_a_function_import(tmp_path):
    # The checker itself: a relative import at the top and one inside a function make a cycle.
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("from .a import f\n")
    (pkg / "sub" / "a.py").write_text("from ..b import g\n\ndef f():\n    return g()\n")
    (pkg / "b.py").write_text("def g():\n    from .sub import a\n    return a\n")
    graph = import_graph(module_files(pkg, "pkg"), "pkg")
    assert graph["pkg.sub.a"] == {"pkg.b"} and graph["pkg.b"] == {"pkg.sub.a"}
    assert find_cycles(graph) == [["pkg.b", "pkg.sub.a", "pkg.b"]]
    (pkg / "b.py").write_text("def g():\n    return 1\n")
    assert find_cycles(import_graph(module_files(pkg, "pkg"), "pkg")) == []


def private_imports(modules: dict[str, Path], package: str = PACKAGE) -> list[str]:
    """Every ``from <one of ours> import _name`` (a private name of another module), as
    'importer: module._name'. Attribute access (``obj._x``) is ruff's SLF001."""
    found = []
    for name, path in modules.items():
        is_package = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if not isinstance(node, ast.ImportFrom):
                continue
            base = _resolve(name, is_package, node.level, node.module)
            if base != package and not base.startswith(package + "."):
                continue
            found += [f"{name}: {base}.{alias.name}" for alias in node.names
                      if alias.name.startswith("_") and not alias.name.startswith("__")]
    return found


def test_no_module_imports_another_s_private_name():
    bad = private_imports(module_files())
    assert not bad, "private names imported from another module:\n" + "\n".join(bad)


def test_the_private_import_check_sees_one(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("def _f():\n    return 1\n")
    (pkg / "b.py").write_text("from .a import _f\nfrom numpy import _core\n")
    assert private_imports(module_files(pkg, "pkg"), "pkg") == ["pkg.b: pkg.a._f"]


MAX_MODULE_LINES = 500      # issue 22: no module of pso_ik_ros over this (none generated or data)


def test_no_module_is_over_500_lines():
    long = sorted(f"{name}: {len(path.read_text().splitlines())} lines"
                  for name, path in module_files().items()
                  if len(path.read_text().splitlines()) > MAX_MODULE_LINES)
    assert not long, f"modules over {MAX_MODULE_LINES} lines:\n" + "\n".join(long)
