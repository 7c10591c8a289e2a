"""The layer rule of docs/architecture.md, checked on the source with ``ast``.

Layers, bottom up: core (errors, rotations, sensors, base, outputs, registry,
data/model) → data → preprocessing, detectors, factors → arrays → estimators →
pipeline → eval → commands/cli. Every ``import``/``from ... import`` in every
footnav module counts, including those inside functions (they hide cycles) and
under ``if TYPE_CHECKING``. A module may import its own layer or lower ones; the
module import graph has no cycles.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "footnav"

# (module prefix, layer); the longest matching prefix wins
LAYERS = {
    "footnav": 0,
    "footnav.errors": 0,
    "footnav.rotations": 0,
    "footnav.sensors": 0,
    "footnav.base": 0,
    "footnav.outputs": 0,
    "footnav.registry": 0,
    "footnav.data.model": 0,
    "footnav.data": 1,
    "footnav.preprocessing": 2,
    "footnav.detectors": 2,
    "footnav.factors": 2,
    "footnav.arrays": 3,
    "footnav.estimators": 4,
    "footnav.pipeline": 5,
    "footnav.eval": 6,
    "footnav.commands": 7,
    "footnav.cli": 7,
    "footnav.__main__": 7,
}
NAMES = {0: "core", 1: "data", 2: "preprocessing/detectors/factors", 3: "arrays", 4: "estimators",
         5: "pipeline", 6: "eval", 7: "commands"}


def layer(module: str) -> int:
    best = max((p for p in LAYERS if module == p or module.startswith(p + ".")), key=len)
    return LAYERS[best]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def is_module(name: str) -> bool:
    p = ROOT.parent.joinpath(*name.split("."))
    return p.with_suffix(".py").is_file() or (p / "__init__.py").is_file()


def imports_of(path: Path, me: str | None = None) -> list[tuple[str, int]]:
    """(imported footnav module, line) for every import statement in ``path``
    (module ``me``, default: from its place in the tree)."""
    me = me or module_name(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names if a.name.split(".")[0] == "footnav"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "footnav":
                continue
            for a in node.names:  # ``from footnav.x import y`` imports module x.y when y is one
                sub = f"{mod}.{a.name}"
                out.append((sub if is_module(sub) else mod, node.lineno))
    return out


def graph() -> dict[str, list[tuple[str, int]]]:
    return {module_name(p): imports_of(p) for p in sorted(ROOT.rglob("*.py"))}


def test_layer_table_covers_the_packages():
    top = {module_name(p).split(".")[1] for p in ROOT.rglob("*.py") if module_name(p) != "footnav"}
    assert top <= {p.split(".")[1] for p in LAYERS if p != "footnav"}, "a new top-level module needs a layer"


def test_no_module_imports_a_higher_layer():
    bad = []
    for mod, edges in graph().items():
        for target, line in edges:
            if layer(target) > layer(mod):
                bad.append(f"{mod}:{line} ({NAMES[layer(mod)]}) imports {target} ({NAMES[layer(target)]})")
    assert not bad, "upward imports:\n" + "\n".join(bad)


def find_cycle(g: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in sorted(g.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state and (c := visit(m)):
                return c
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(g):
        if n not in state and (c := visit(n)):
            return c
    return None


def test_no_import_cycles_between_modules():
    g = {mod: {t for t, _ in edges if t != mod} for mod, edges in graph().items()}
    cycle = find_cycle(g)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_no_import_cycles_between_packages():
    def pkg(m):
        return ".".join(m.split(".")[:2])

    g: dict[str, set[str]] = {}
    for mod, edges in graph().items():
        g.setdefault(pkg(mod), set()).update(pkg(t) for t, _ in edges if pkg(t) != pkg(mod))
    cycle = find_cycle(g)
    assert cycle is None, "package cycle: " + " -> ".join(cycle)


@pytest.mark.parametrize("source, found", [
    ("import numpy\n\ndef f():\n    from footnav.eval import metrics\n", ("footnav.eval.metrics", 4)),
    ("import footnav.commands.run\n", ("footnav.commands.run", 1)),
    ("from footnav.estimators import make_estimator\n", ("footnav.estimators", 1)),
    ("from ..preprocessing import saturation\n", ("footnav.preprocessing.saturation", 1)),
])
def test_the_scanner_sees_function_level_relative_and_plain_imports(tmp_path, source, found):
    f = tmp_path / "probe.py"
    f.write_text(source)
    assert imports_of(f, me="footnav.data.probe") == [found]
    assert layer(found[0]) > layer("footnav.data.probe")


def test_find_cycle_reports_a_cycle_and_none_for_a_dag():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None
