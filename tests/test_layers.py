"""The import graph of crawler_gym: no cycle (function-level imports included) and no lower layer importing a
higher one (physics < envs < planning < evaluation < training < cli; protocol, cli_args, plotting and runtime are
leaves any layer may use); nothing in crawler_gym imports the repository's ``benchmarks`` or top-level
``training`` folders.

Run as a script (``python tests/test_layers.py``) to print every cycle and violation.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "crawler_gym"

#: Layer ranks: a module may import its own layer and lower ones.
RANKS = {"physics": 0, "envs": 1, "planning": 2, "evaluation": 3, "training": 4, "cli": 5}
#: Top-level modules of the package and their layer: the package root registers the env ids and the policies and
#: the SB3 adapter act on the envs; the leaves (see LEAVES) are listed there.
TOP_LEVEL = {"": "envs", "policies": "envs", "inference": "envs", "policy_export": "envs", "sb3": "envs", "cli": "cli"}
#: Modules any layer may import; a leaf imports only the physics and other leaves.
LEAVES = {"protocol", "cli_args", "plotting", "runtime"}
#: Repository folders outside the package that it must never import.
FORBIDDEN_TOP = {"benchmarks", "training"}


# ------------------------------------------------------------------------------------------------ the graph
def modules(root: Path, package: str) -> dict[str, Path]:
    """Every module of ``package`` (a folder under ``root``) by dotted name; a package by its ``__init__``."""
    out = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _known(name: str, mods: dict[str, Path]) -> str | None:
    """The longest prefix of ``name`` that is a module of the package."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        cand = ".".join(parts[:i])
        if cand in mods:
            return cand
    return None


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    """Ids of the nodes under ``if TYPE_CHECKING:``: imports for annotations only, never executed, so no cycle."""
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If):
            test = node.test
            name = test.id if isinstance(test, ast.Name) else test.attr if isinstance(test, ast.Attribute) else None
            if name == "TYPE_CHECKING":
                out.update(id(n) for stmt in node.body for n in ast.walk(stmt))
    return out


def imports(root: Path, package: str) -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """(graph, external): for each module the package modules it imports anywhere in its body (module level,
    inside functions, classes or ``if`` blocks), and the top-level names of the absolute imports outside it."""
    mods = modules(root, package)
    graph: dict[str, set[str]] = {m: set() for m in mods}
    external: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        is_pkg = path.name == "__init__.py"
        tree = ast.parse(path.read_text(), filename=str(path))
        type_only = _type_checking_nodes(tree)
        for node in ast.walk(tree):
            if id(node) in type_only:
                continue
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    parts = mod.split(".") if is_pkg else mod.split(".")[:-1]
                    parts = parts[: len(parts) - (node.level - 1)]
                    base = ".".join(parts + ([node.module] if node.module else []))
                else:
                    base = node.module or ""
                # ``from pkg import sub``: the submodule where it is one, else the package itself.
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
            for t in targets:
                if t.split(".")[0] == package:
                    hit = _known(t, mods)
                    if hit is not None and hit != mod:
                        graph[mod].add(hit)
                elif t:
                    external[mod].add(t.split(".")[0])
    return graph, external


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def layer(mod: str) -> str | None:
    """The layer of a package module (``RANKS`` key or "leaf"); None for a module no rule places."""
    rel = mod.split(".")[1:]
    head = rel[0] if rel else ""
    if head in LEAVES and len(rel) == 1:
        return "leaf"
    if head in RANKS and head != "cli":
        return head
    if len(rel) <= 1:
        return TOP_LEVEL.get(head)
    return None


def violations(graph: dict[str, set[str]], external: dict[str, set[str]]) -> list[str]:
    """Every import that breaks the layering, every module no rule places, every forbidden outside import."""
    bad = []
    for mod in sorted(graph):
        a = layer(mod)
        if a is None:
            bad.append(f"{mod}: no layer (add it to TOP_LEVEL, LEAVES or a layer package)")
            continue
        for dep in sorted(graph[mod]):
            b = layer(dep)
            if b is None or b == "leaf":
                continue  # an unplaced module is reported on its own line; a leaf is usable from anywhere
            if a == "leaf" and b != "physics":
                bad.append(f"{mod} (leaf) imports {dep} ({b}): a leaf may import only the physics and other leaves")
            elif a != "leaf" and RANKS[a] < RANKS[b]:
                bad.append(f"{mod} ({a}) imports {dep} ({b}): a lower layer imports a higher one")
        for top in sorted(external[mod] & FORBIDDEN_TOP):
            bad.append(f"{mod} imports the repository's top-level {top!r}, which is not part of the package")
    return bad


# ----------------------------------------------------------------------------------------------------- tests
def test_crawler_gym_has_no_import_cycle():
    graph, _ = imports(ROOT, PACKAGE)
    assert len(graph) > 20  # the walk found the package
    found = cycles(graph)
    assert not found, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in found)


def test_no_lower_layer_imports_a_higher_one():
    graph, external = imports(ROOT, PACKAGE)
    bad = violations(graph, external)
    assert not bad, "layering violations:\n" + "\n".join(bad)


def test_evaluation_never_imports_training():
    graph, _ = imports(ROOT, PACKAGE)
    for mod, deps in graph.items():
        if mod.startswith(f"{PACKAGE}.evaluation"):
            assert not [d for d in deps if d.startswith(f"{PACKAGE}.training")], mod


def _write(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        p = root / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)


def test_the_check_finds_a_function_level_cycle_and_an_upward_import(tmp_path):
    """The checker on a made-up package: a cycle through a function-level relative import, an upward import, a
    leaf importing a layer, a forbidden outside import, and a module no rule places are all reported; an import under
    ``if TYPE_CHECKING:`` is not."""
    pkg = "fakepkg"
    _write(
        tmp_path,
        {
            f"{pkg}/__init__.py": "",
            f"{pkg}/protocol.py": "def f():\n    from .envs import b\n",
            f"{pkg}/physics/__init__.py": "from . import a\n",
            f"{pkg}/physics/a.py": "def g():\n    from ..envs import b\n",
            f"{pkg}/envs/__init__.py": "",
            f"{pkg}/envs/b.py": "from ..physics.a import g\n",
            f"{pkg}/envs/typed.py": "import typing\nif typing.TYPE_CHECKING:\n    from ..evaluation import c\n",
            f"{pkg}/evaluation/__init__.py": "",
            f"{pkg}/evaluation/c.py": "import benchmarks.recipes\nfrom .. import protocol\nfrom ..physics import a\n",
            f"{pkg}/stray.py": "",
        },
    )
    graph, external = imports(tmp_path, pkg)
    assert graph[f"{pkg}.physics"] == {f"{pkg}.physics.a"}  # ``from . import a``: the submodule
    assert graph[f"{pkg}.physics.a"] == {f"{pkg}.envs.b"}  # found inside the function
    assert graph[f"{pkg}.evaluation.c"] == {f"{pkg}.physics.a", f"{pkg}.protocol"}
    assert graph[f"{pkg}.envs.typed"] == set()  # an import for annotations only is never executed
    assert cycles(graph) == [[f"{pkg}.envs.b", f"{pkg}.physics.a"]]
    bad = "\n".join(violations(graph, external))
    assert f"{pkg}.physics.a (physics) imports {pkg}.envs.b (envs)" in bad
    assert f"{pkg}.protocol (leaf) imports {pkg}.envs.b (envs)" in bad
    assert f"{pkg}.evaluation.c imports the repository's top-level 'benchmarks'" in bad
    assert f"{pkg}.stray: no layer" in bad
    assert f"{pkg}.evaluation.c (evaluation)" not in bad  # evaluation -> physics is allowed


@pytest.mark.parametrize(
    "mod, expect",
    [
        ("crawler_gym", "envs"),
        ("crawler_gym.policies", "envs"),
        ("crawler_gym.protocol", "leaf"),
        ("crawler_gym.cli", "cli"),
        ("crawler_gym.evaluation.cli", "evaluation"),
        ("crawler_gym.planning.sampling", "planning"),
        ("crawler_gym.physics.kernel", "physics"),
        ("crawler_gym.training.train", "training"),
        ("crawler_gym.unknown", None),
    ],
)
def test_layer_of_each_kind_of_module(mod, expect):
    assert layer(mod) == expect


if __name__ == "__main__":
    g, ext = imports(ROOT, PACKAGE)
    for c in cycles(g):
        print("cycle:", " <-> ".join(c))
    for line in violations(g, ext):
        print(line)
