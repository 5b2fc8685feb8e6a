"""The layers of docs/design.md, checked on the source: dacs_bus imports none of the
others, services and world import only dacs_bus (and not each other), deploy may import
all; and no import circle between files.

Every import statement counts, at any depth: under ``if TYPE_CHECKING:`` and inside
functions too. ``from . import x`` is an arrow to the submodule ``x`` when ``x`` is one
(a ``.py`` file, a package or a C extension's source beside it), else to the package's
``__init__``; importing ``a.b.c`` also runs ``a`` and ``a.b`` (arrows to them) unless
they are packages the importing module is itself inside, which are running already."""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LAYERS = ("dacs_bus", "services", "world", "deploy")
MAY_IMPORT = {"dacs_bus": set(), "services": {"dacs_bus"}, "world": {"dacs_bus"},
              "deploy": {"dacs_bus", "services", "world"}}


def _name(root: Path, path: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph(root: Path, packages=LAYERS) -> dict[str, set[str]]:
    """module -> the modules of ``packages`` it imports (their files run)."""
    files = {_name(root, p): p for pkg in packages for p in (root / pkg).rglob("*.py")}

    def submodule(pkg: str, name: str) -> str | None:
        full = f"{pkg}.{name}"
        if full in files or (root.joinpath(*pkg.split(".")) / f"{name}.c").exists():
            return full
        return None

    graph = {}
    for mod, path in files.items():
        here = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = (".".join(here[:len(here) - node.level + 1] + ([node.module] if node.module else []))
                        if node.level else node.module)
                subs = [s for s in (submodule(base, a.name) for a in node.names) if s]
                targets.update(subs)
                if len(subs) < len(node.names):
                    targets.add(base)
        deps = set()
        for t in targets:
            parts = t.split(".")
            for i in range(1, len(parts) + 1):
                q = ".".join(parts[:i])
                inside = mod.startswith(q + ".") and q != t  # a package this module is in: already running
                if q in files and q != mod and not inside:
                    deps.add(q)
        graph[mod] = deps
    return graph


def wrong_arrows(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    return sorted((m, t) for m, ts in graph.items() for t in ts
                  if t.split(".")[0] != m.split(".")[0] and t.split(".")[0] not in MAY_IMPORT[m.split(".")[0]])


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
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
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_layers_point_down_and_no_file_imports_itself_back():
    graph = import_graph(ROOT)
    assert len(graph) > 100
    assert wrong_arrows(graph) == []
    assert circles(graph) == []


def _tree(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        p = root / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return root


def test_the_check_finds_an_arrow_up_a_type_checking_circle_and_a_package_that_imports_back(tmp_path):
    root = _tree(tmp_path, {
        "dacs_bus/__init__.py": "",
        "dacs_bus/service.py": "def f():\n    from deploy.security import x\n",   # up, inside a function
        "services/__init__.py": "",
        "services/a.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .b import B\n",
        "services/b.py": "from .a import A\n",
        "world/__init__.py": "from .sim import Simulation\n",
        "world/sim.py": "from . import sensors\nfrom . import Thing\n",   # a name of the package: back
        "world/sensors.py": "",
        "deploy/__init__.py": "",
        "deploy/security/__init__.py": "from world import sim\nfrom services import a\n",
    })
    graph = import_graph(root)
    assert wrong_arrows(graph) == [("dacs_bus.service", "deploy"), ("dacs_bus.service", "deploy.security")]
    assert sorted(circles(graph)) == [["services.a", "services.b"], ["world", "world.sim"]]
    assert "world.sensors" in graph["world.sim"]                   # a submodule, not the package
    (root / "world/sim.py").write_text("from . import sensors\n")
    assert circles(import_graph(root)) == [["services.a", "services.b"]]
