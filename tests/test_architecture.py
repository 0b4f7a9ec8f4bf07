"""The package's import rules, read from the source with `ast` (nothing is imported).

Every module under src/xrlflight is parsed; its imports are collected wherever they stand
(module level or inside functions), ``import x.y`` and ``from x import y`` alike, with
``from xrlflight.pkg import module`` resolved to the module. The rules:

(a) no import cycle among the package's modules;
(b) the rooms are layered, in this order: a module may import its own room and earlier rooms
    only (``xrlflight/__init__.py`` may import only ``envs.registration``; ``data`` holds
    package data, no code, and may be named by anyone);
(c) no module imports a private (underscore-prefixed) name of another module, or reaches one
    through a module it imported (``mod._name``); a private module (``explain/_sums.py``) is
    private to its package;
(d) no module is longer than MAX_LINES lines.

Each test lists every offender with file, line and rule, so one run shows all that is left.
"""

from __future__ import annotations

import ast
import itertools
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import pytest

PACKAGE = "xrlflight"
SRC = Path(__file__).resolve().parents[1] / "src" / PACKAGE
ROOMS = (
    "common",
    "explain",
    "envs",
    "agents",
    "controllers",
    "runs",
    "flights",
    "reports",
    "viewer",
    "studies",
    "cliffworld_study",
    "demo",
    "cli",
)
DATA_ROOMS = ("data",)  # package data (agents, reference profiles): no code
ROOT_MAY_IMPORT = ("xrlflight.envs.registration",)
MAX_LINES = 600


@dataclass
class Module:
    name: str
    path: Path
    lines: int
    tree: ast.Module
    # (target module, line, imported name or None when the module itself is imported)
    imports: list[tuple[str, int, str | None]] = field(default_factory=list)
    # (owning module, private name, line, how): private names taken from other modules
    private_uses: list[tuple[str, str, int, str]] = field(default_factory=list)

    @property
    def rel(self) -> str:
        return str(self.path.relative_to(SRC.parent))


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC.parent).with_suffix("").parts
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _owner(dotted: str, modules) -> str | None:
    """The longest prefix of `dotted` that is one of our modules."""
    parts = dotted.split(".")
    for n in range(len(parts), 0, -1):
        candidate = ".".join(parts[:n])
        if candidate in modules:
            return candidate
    return None


def _resolve_from(mod: Module, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    package = mod.name.split(".")
    if mod.path.name != "__init__.py":
        package = package[:-1]
    base = package[: len(package) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _attribute_chain(node: ast.Attribute) -> tuple[str, list[str]] | None:
    attrs = []
    while isinstance(node, ast.Attribute):
        attrs.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    return node.id, attrs[::-1]


def _collect(mod: Module, modules) -> None:
    bound: dict[str, str] = {}  # local name -> one of our modules
    for node in ast.walk(mod.tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] != PACKAGE:
                    continue
                target = _owner(alias.name, modules)
                if target is None:
                    continue
                mod.imports.append((target, node.lineno, None))
                if alias.asname:
                    bound[alias.asname] = target
                else:
                    bound[PACKAGE] = PACKAGE
        elif isinstance(node, ast.ImportFrom):
            source = _resolve_from(mod, node)
            if source.split(".")[0] != PACKAGE:
                continue
            for alias in node.names:
                submodule = f"{source}.{alias.name}"
                if submodule in modules:
                    mod.imports.append((submodule, node.lineno, None))
                    bound[alias.asname or alias.name] = submodule
                    continue
                target = _owner(source, modules)
                if target is None:
                    continue
                mod.imports.append((target, node.lineno, alias.name))
                if _is_private(alias.name) and target != mod.name:
                    mod.private_uses.append(
                        (target, alias.name, node.lineno, f"from {source} import {alias.name}")
                    )
    for node in ast.walk(mod.tree):
        if not isinstance(node, ast.Attribute) or not isinstance(node.ctx, ast.Load):
            continue
        chain = _attribute_chain(node)
        if chain is None or chain[0] not in bound:
            continue
        current = bound[chain[0]]
        for attr in chain[1]:
            if f"{current}.{attr}" in modules:
                current = f"{current}.{attr}"
                continue
            # (ast.walk also visits the inner attributes of a chain: one entry per line)
            seen = {(owner, name, line) for owner, name, line, _ in mod.private_uses}
            key = (current, attr, node.lineno)
            if _is_private(attr) and current != mod.name and key not in seen:
                mod.private_uses.append((*key, f"{chain[0]}.{attr}"))
            break


@cache
def _modules() -> dict[str, Module]:
    modules: dict[str, Module] = {}
    for path in sorted(SRC.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        name = _module_name(path)
        modules[name] = Module(name, path, len(text.splitlines()), ast.parse(text, str(path)))
    for mod in modules.values():
        _collect(mod, modules)
    return modules


def _room(name: str) -> str | None:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else None


def _where(mod: Module, line: int) -> str:
    return f"{mod.rel}:{line}"


def _report(rule: str, problems: list[str]) -> None:
    """Fail with every problem, one per line, in file and line order."""
    if problems:

        def order(p: str):
            where = p.split(": ", 1)[0].split(":")
            return where[0], int(where[1]) if len(where) > 1 and where[1].isdigit() else 0

        pytest.fail(f"{rule}:\n  " + "\n  ".join(sorted(set(problems), key=order)), pytrace=False)


def _edges() -> dict[str, dict[str, int]]:
    """module -> {imported module: first line}, self-imports left out."""
    edges: dict[str, dict[str, int]] = {}
    for mod in _modules().values():
        out = edges.setdefault(mod.name, {})
        for target, line, _ in mod.imports:
            if target != mod.name:
                out[target] = min(line, out.get(target, line))
    return edges


def _strongly_connected(edges: dict[str, dict[str, int]]) -> list[list[str]]:
    """Tarjan's algorithm (iterative): the components with more than one module."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components = []
    counter = 0
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges.get(child, {})))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    component.append(w)
                    if w == node:
                        break
                if len(component) > 1:
                    components.append(sorted(component))
    return components


def _a_cycle(component: list[str], edges: dict[str, dict[str, int]]) -> list[str]:
    """One shortest cycle through the component's first module (breadth first)."""
    members = set(component)
    start = component[0]
    previous: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for child in sorted(edges.get(node, {})):
                if child not in members:
                    continue
                if child == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(previous[path[-1]])
                    return [start, *reversed(path[:-1]), start]
                if child not in previous:
                    previous[child] = node
                    following.append(child)
        frontier = following
    return component


def test_the_scan_sees_the_package():
    modules = _modules()
    assert "xrlflight" in modules and "xrlflight.cli.main" in modules
    # from-imports of a module resolve to the module, function-level imports count
    main = modules["xrlflight.cli.main"]
    targets = {t for t, _, _ in main.imports}
    assert "xrlflight.cli.explain" in targets
    assert any(t == "xrlflight.runs.agent_file" for t, _, _ in modules["xrlflight.cli.evaluate"]
               .imports)


def test_no_import_cycles():
    edges = _edges()
    modules = _modules()
    problems = []
    for component in _strongly_connected(edges):
        cycle = _a_cycle(component, edges)
        steps = [
            f"{a} -> {b} ({_where(modules[a], edges[a][b])})"
            for a, b in itertools.pairwise(cycle)
        ]
        problems.append(
            f"cycle among {len(component)} modules ({', '.join(component)}):\n    "
            + "\n    ".join(steps)
        )
    _report("import cycles (rule a)", problems)


def _room_problems(modules: dict[str, Module]) -> list[str]:
    problems = []
    for mod in modules.values():
        room = _room(mod.name)
        if mod.name == PACKAGE:
            for target, line, _ in mod.imports:
                if target not in ROOT_MAY_IMPORT:
                    problems.append(
                        f"{_where(mod, line)}: xrlflight/__init__.py imports {target} "
                        f"(it may import only {', '.join(ROOT_MAY_IMPORT)})"
                    )
            continue
        if room in DATA_ROOMS:
            for target, line, _ in mod.imports:
                problems.append(f"{_where(mod, line)}: package data imports {target}")
            continue
        if room not in ROOMS:
            problems.append(f"{mod.rel}: {mod.name} is in no room (rooms: {', '.join(ROOMS)})")
            continue
        for target, line, _ in mod.imports:
            target_room = _room(target)
            if target == PACKAGE or target_room == room or target_room in DATA_ROOMS:
                continue
            if target_room not in ROOMS:
                problems.append(f"{_where(mod, line)}: {mod.name} imports {target}, in no room")
            elif ROOMS.index(target_room) > ROOMS.index(room):
                problems.append(
                    f"{_where(mod, line)}: {mod.name} ({room}) imports {target} "
                    f"({target_room}, a later room)"
                )
    return problems


def test_rooms_import_only_themselves_and_earlier_rooms():
    _report("room order (rule b)", _room_problems(_modules()))


def test_no_private_names_of_other_modules():
    modules = _modules()
    problems = []
    for mod in modules.values():
        for owner, name, line, how in mod.private_uses:
            problems.append(f"{_where(mod, line)}: {how} (private {name} of {owner})")
        for target, line, _ in mod.imports:
            parts = target.split(".")
            for i, part in enumerate(parts):
                if not _is_private(part):
                    continue
                package = ".".join(parts[:i])
                if not (mod.name == package or mod.name.startswith(package + ".")):
                    problems.append(
                        f"{_where(mod, line)}: imports {target}, a private module of {package}"
                    )
                break
    _report("private names (rule c)", problems)


def test_no_module_is_too_long():
    _report(
        f"modules over {MAX_LINES} lines (rule d)",
        [f"{m.rel}: {m.lines} lines" for m in _modules().values() if m.lines > MAX_LINES],
    )


# ---- the checker itself, on made-up sources ------------------------------------------------


@pytest.mark.parametrize(
    ("edges", "want"),
    [
        ({"a": {"b": 1}, "b": {"a": 1}}, [["a", "b"]]),
        ({"a": {"b": 1}, "b": {"c": 1}, "c": {}}, []),
        ({"a": {"b": 1}, "b": {"c": 1}, "c": {"a": 1}, "d": {"a": 1}}, [["a", "b", "c"]]),
    ],
)
def test_cycle_finder(edges, want):
    found = _strongly_connected(edges)
    assert found == want
    for component in found:
        cycle = _a_cycle(component, edges)
        assert cycle[0] == cycle[-1] and set(cycle) == set(component)


def test_private_use_detection(tmp_path):
    source = (
        "from xrlflight.explain import _sums\n"
        "from xrlflight.runs import agent_file\n"
        "from xrlflight.runs.config import _hidden, preset\n"
        "def f():\n"
        "    return agent_file._load(1), preset\n"
    )
    names = {"xrlflight.explain", "xrlflight.explain._sums", "xrlflight.runs",
             "xrlflight.runs.agent_file", "xrlflight.runs.config", "xrlflight.reports.x"}
    mod = Module("xrlflight.reports.x", SRC / "reports" / "x.py", 5, ast.parse(source))
    _collect(mod, names)
    assert ("xrlflight.explain._sums", 1, None) in mod.imports
    assert ("xrlflight.runs.config", 3, "_hidden") in mod.imports
    uses = {(owner, name) for owner, name, _, _ in mod.private_uses}
    assert uses == {("xrlflight.runs.config", "_hidden"), ("xrlflight.runs.agent_file", "_load")}


def test_room_rule_detection():
    def module(name, *targets):
        path = SRC.joinpath(*name.split(".")[1:]).with_suffix(".py")
        m = Module(name, path, 1, ast.parse(""))
        m.imports = [(t, 1, None) for t in targets]
        return m

    fake = [
        module("xrlflight", "xrlflight.envs.registration", "xrlflight.cli.main"),
        module("xrlflight.envs.x", "xrlflight.common.files", "xrlflight.runs.config"),
        module("xrlflight.cli.y", "xrlflight", "xrlflight.common.files", "xrlflight.demo"),
        module("xrlflight.demo", "xrlflight.viewer.report", "xrlflight.cli.main"),
        module("xrlflight.elsewhere.z"),
    ]
    problems = _room_problems({m.name: m for m in fake})
    assert len(problems) == 4, problems
    assert "xrlflight/__init__.py imports xrlflight.cli.main" in problems[0]
    assert "xrlflight.envs.x (envs) imports xrlflight.runs.config (runs" in problems[1]
    assert "xrlflight.demo (demo) imports xrlflight.cli.main (cli" in problems[2]
    assert "in no room" in problems[3]
