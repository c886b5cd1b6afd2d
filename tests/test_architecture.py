"""The package layout's dependency rules, read statically (ast) from the import statements of
plant_sim and ecu_emulator (every import, also those inside functions):

- no cycle between modules;
- plant_sim imports nothing from ecu_emulator (the plant knows nothing of the ECU or of CAN);
- ecu/interface.py imports no backend (ecu.mil, ecu.sil) and no factory;
- the MIL backend never imports the SIL one, nor the SIL the MIL one.

The checker itself is tested on small synthetic graphs, so that it is shown to fail on each rule.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("plant_sim", "ecu_emulator")

Graph = Mapping[str, frozenset[str]]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, node.module] if node.module else base)


def imports_of(path: Path, known: set[str], module: str | None = None) -> frozenset[str]:
    """The project modules ``path`` (module ``module``, by default from its path) imports;
    ``from pkg import mod`` counts as ``pkg.mod`` when that is a module."""
    module = module or module_name(path)
    tree = ast.parse(path.read_text(), str(path))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, path.name == "__init__.py", node)
            names = [f"{target}.{a.name}" if f"{target}.{a.name}" in known else target for a in node.names]
        else:
            continue
        for name in names:
            # the longest known module the name starts with (import a.b.c -> a.b.c, or a.b)
            parts = name.split(".")
            for i in range(len(parts), 0, -1):
                cand = ".".join(parts[:i])
                if cand in known:
                    found.add(cand)
                    break
    found.discard(module)
    return frozenset(found)


def project_graph() -> dict[str, frozenset[str]]:
    files = [p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))]
    known = {module_name(p) for p in files}
    return {module_name(p): imports_of(p, known) for p in files}


def find_cycle(graph: Graph) -> list[str] | None:
    """One import cycle (as a closed path a -> ... -> a), or None."""
    WHITE, GREY, BLACK = 0, 1, 2
    colour = dict.fromkeys(graph, WHITE)
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        colour[m] = GREY
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if colour.get(d, BLACK) == GREY:
                return [*stack[stack.index(d) :], d]
            if colour.get(d) == WHITE:
                cyc = visit(d)
                if cyc is not None:
                    return cyc
        stack.pop()
        colour[m] = BLACK
        return None

    for m in sorted(graph):
        if colour[m] == WHITE:
            cyc = visit(m)
            if cyc is not None:
                return cyc
    return None


def _under(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def _edges(graph: Graph, source: str, targets: Iterable[str]) -> list[str]:
    tg = tuple(targets)
    return sorted(
        f"{m} -> {d}" for m, deps in graph.items() if _under(m, source) for d in deps if any(_under(d, t) for t in tg)
    )


def violations(graph: Graph) -> list[str]:
    """Every broken rule of the layout, in words (empty when the layout holds)."""
    out: list[str] = []
    cyc = find_cycle(graph)
    if cyc is not None:
        out.append("import cycle: " + " -> ".join(cyc))
    out += [f"plant imports the ECU package: {e}" for e in _edges(graph, "plant_sim", ["ecu_emulator"])]
    out += [
        f"interface imports a backend: {e}"
        for e in _edges(
            graph,
            "ecu_emulator.ecu.interface",
            ["ecu_emulator.ecu.mil", "ecu_emulator.ecu.sil", "ecu_emulator.ecu.factory"],
        )
    ]
    out += [f"MIL imports SIL: {e}" for e in _edges(graph, "ecu_emulator.ecu.mil", ["ecu_emulator.ecu.sil"])]
    out += [f"SIL imports MIL: {e}" for e in _edges(graph, "ecu_emulator.ecu.sil", ["ecu_emulator.ecu.mil"])]
    return out


# ------------------------------------------------------------------------------------------------
def test_the_project_keeps_its_layout() -> None:
    graph = project_graph()
    assert "ecu_emulator.ecu.interface" in graph and "plant_sim.plant" in graph
    assert len(graph) > 30, "the module scan found too few modules"
    assert violations(graph) == []


def test_the_scan_sees_real_edges() -> None:
    """The import reader finds the edges that are known to exist (also those inside functions)."""
    g = project_graph()
    assert "ecu_emulator.ecu.interface" in g["ecu_emulator.ecu.mil.task"]
    assert "ecu_emulator.ecu.sil.ffi" in g["ecu_emulator.ecu.sil.can_layer"]
    assert "ecu_emulator.ecu.sil.task" in g["ecu_emulator.ecu.factory"]  # a function-level import
    assert "ecu_emulator.cli.run" in g["ecu_emulator.cli"]  # from ecu_emulator.cli import run
    assert "plant_sim.plant" in g["ecu_emulator.bench.plant_node"]


def _g(edges: dict[str, set[str]]) -> dict[str, frozenset[str]]:
    mods = set(edges) | {d for ds in edges.values() for d in ds}
    return {m: frozenset(edges.get(m, set())) for m in mods}


def test_checker_finds_a_cycle() -> None:
    g = _g(
        {
            "ecu_emulator.a": {"ecu_emulator.b"},
            "ecu_emulator.b": {"ecu_emulator.c"},
            "ecu_emulator.c": {"ecu_emulator.a"},
        }
    )
    cyc = find_cycle(g)
    assert cyc is not None and cyc[0] == cyc[-1] and set(cyc) == {"ecu_emulator.a", "ecu_emulator.b", "ecu_emulator.c"}
    assert any(v.startswith("import cycle") for v in violations(g))
    assert find_cycle(_g({"a": {"b"}, "b": {"c"}})) is None


@pytest.mark.parametrize(
    ("edges", "rule"),
    [
        ({"plant_sim.can_node": {"ecu_emulator.canbus.codec"}}, "plant imports the ECU package"),
        ({"ecu_emulator.ecu.interface": {"ecu_emulator.ecu.sil.task"}}, "interface imports a backend"),
        ({"ecu_emulator.ecu.interface": {"ecu_emulator.ecu.mil.task"}}, "interface imports a backend"),
        ({"ecu_emulator.ecu.mil.task": {"ecu_emulator.ecu.sil.ffi"}}, "MIL imports SIL"),
        ({"ecu_emulator.ecu.sil.task": {"ecu_emulator.ecu.mil.controllers"}}, "SIL imports MIL"),
    ],
)
def test_checker_flags_each_rule(edges: dict[str, set[str]], rule: str) -> None:
    found = violations(_g(edges))
    assert len(found) == 1 and found[0].startswith(rule), found


def test_reader_resolves_relative_and_from_imports(tmp_path: Path) -> None:
    known = {"ecu_emulator", "ecu_emulator.ecu", "ecu_emulator.ecu.sil", "ecu_emulator.ecu.sil.ffi", "plant_sim.plant"}
    src = tmp_path / "probe.py"
    src.write_text("from . import ffi\nfrom .. import sil\nimport numpy\n\ndef f():\n    import plant_sim.plant\n")
    got = imports_of(src, known, module="ecu_emulator.ecu.sil.probe")
    assert got == {"ecu_emulator.ecu.sil.ffi", "ecu_emulator.ecu.sil", "plant_sim.plant"}
