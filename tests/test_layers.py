"""Layers you can see (issue 23): the import graph of ``src/phongref`` has no cycle, every module
imports only from its own layer or below, and the scene's nouns load without the engine.

The graph is read with :mod:`ast`, not by importing: an import inside a function counts (it
is a dependency all the same), one under ``if TYPE_CHECKING:`` does not (it never runs);
relative imports are resolved. ``from .x import y`` depends on ``x``, and on ``x.y`` too where
that is a module. A package (``phongref.raster``, a folder) is its ``__init__`` plus its
modules; in :data:`LAYERS` its name stands for all of them.
"""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "phongref"

#: The layers of the package, bottom to top (docs/architecture.md draws them). A module may
#: import from its own layer and the layers below it, never from one above.
LAYERS = (
    # foundations: errors, the version and environment, platform checks, progress lines, image files and
    # metrics, the cluster
    ("phongref.errors", "phongref.version", "phongref.environment", "phongref._platform", "phongref.progress",
     "phongref.metrics", "phongref.imageio", "phongref.distributed"),
    # the nouns and their validation, the shading modes as data, camera matrices
    ("phongref.modes", "phongref.scene", "phongref.camera", "phongref.profiles"),
    # mesh files, generators, normals, surfaces
    ("phongref.normals", "phongref.implicit", "phongref.meshes", "phongref.surfaces"),
    # an object's mesh, the scene's warnings, scene files read with their warnings
    ("phongref.sources", "phongref.checks", "phongref.loader"),
    # the engine: Dr.Jit types, assembly, the reflection model
    ("phongref.backend", "phongref.records", "phongref.geometry", "phongref.shade"),
    # renderers: the registry, the rasterizer, the references, a pixel's terms, the reference cache
    ("phongref.backends", "phongref.raster", "phongref.references", "phongref.inspection", "phongref.cache"),
    # verdicts and the report's pages
    ("phongref.verdict", "phongref.studies", "phongref.report"),
    # validation and comparison
    ("phongref.stress", "phongref.validate", "phongref.comparison", "phongref.mistakes", "phongref.export",
     "phongref.profile", "phongref.testing"),
    # the speed/accuracy trade
    ("phongref.frontier", "phongref.trade"),
    # the benchmark
    ("phongref.bench",),
    # the public package and the command line
    ("phongref", "phongref.cli", "phongref.__main__"),
)

#: What the nouns must load without.
ENGINE = ("drjit", "mitsuba", "pyrender", "trimesh")


def _module_name(path: Path, src: Path) -> str:
    parts = ("phongref", *path.relative_to(src).with_suffix("").parts)
    return ".".join(parts[:-1]) if parts[-1] == "__init__" else ".".join(parts)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _nodes(tree: ast.AST):
    """Every node of ``tree`` except those under ``if TYPE_CHECKING:`` (its ``else`` is kept)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            stack.extend(node.orelse)
            continue
        stack.extend(ast.iter_child_nodes(node))


def import_graph(src: Path = SRC) -> dict[str, set[str]]:
    """module -> the phongref modules it imports (anywhere but under ``if TYPE_CHECKING:``), for
    the package folder ``src``."""
    files = {_module_name(p, src): p for p in src.rglob("*.py")}
    graph = {}
    for module, path in files.items():
        package = module if path.name == "__init__.py" else module.rpartition(".")[0]
        targets = set()
        for node in _nodes(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import):
                targets |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                    source = ".".join(base + ([node.module] if node.module else []))
                else:
                    source = node.module or ""
                targets.add(source)
                targets |= {f"{source}.{a.name}" for a in node.names if f"{source}.{a.name}" in files}
        graph[module] = {t for t in targets if t in files and t != module}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def layer_of(module: str) -> int | None:
    """The index in :data:`LAYERS` of the longest entry naming ``module`` or a package holding it."""
    best = None
    for i, layer in enumerate(LAYERS):
        for name in layer:
            if (module == name or module.startswith(name + ".")) and (best is None or len(name) > len(best[1])):
                best = (i, name)
    return None if best is None else best[0]


def test01_the_import_graph_has_no_cycle():
    graph = import_graph()
    assert len(graph) > 30 and "phongref.scene" in graph and graph["phongref.loader"]  # the graph was read
    found = cycles(graph)
    assert not found, "import cycles (strongly connected components):\n" + "\n".join(
        " ↔ ".join(c) + "\n    " + "\n    ".join(f"{a} -> {', '.join(sorted(graph[a] & set(c)))}" for a in c)
        for c in found)


def test02_every_module_imports_only_from_its_layer_or_below():
    graph = import_graph()
    unplaced = sorted(m for m in graph if layer_of(m) is None)
    assert not unplaced, f"modules in no layer (add them to LAYERS and docs/architecture.md): {unplaced}"
    upward = sorted(f"{a} (layer {layer_of(a) + 1}) imports {b} (layer {layer_of(b) + 1})"
                    for a, targets in graph.items() for b in targets if layer_of(b) > layer_of(a))
    assert not upward, "imports from a higher layer:\n" + "\n".join(upward)


def test03_the_graph_reader_counts_what_runs_and_skips_what_does_not(tmp_path):
    pkg = tmp_path / "phongref"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "leaf.py").write_text("from .. import a\nfrom . import other\n")
    (pkg / "sub" / "other.py").write_text("")
    (pkg / "a.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .b import X\n"
                              "else:\n    from .c import Y\n\ndef f():\n    from .sub import leaf\n")
    (pkg / "b.py").write_text("import phongref.a\n")
    (pkg / "c.py").write_text("")
    graph = import_graph(pkg)
    assert graph["phongref.a"] == {"phongref.c", "phongref.sub", "phongref.sub.leaf"}  # not b: TYPE_CHECKING
    assert graph["phongref.sub.leaf"] == {"phongref", "phongref.a", "phongref.sub", "phongref.sub.other"}
    assert graph["phongref.b"] == {"phongref.a"}
    assert cycles(graph) == [["phongref.a", "phongref.sub.leaf"]]


def test04_the_nouns_load_without_the_engine():
    scene_file = SRC / "validation" / "scenes" / "sphere.toml"
    data = tomllib.loads(scene_file.read_text(encoding="utf-8"))
    assert all(isinstance(o["mesh"], dict) and "generator" in o["mesh"] for o in data["objects"])  # a generator scene
    code = ("import json, sys\n"
            "import phongref.scene\n"
            "nouns = sorted(sys.modules)\n"
            "import phongref\n"
            f"scene = phongref.load_scene({str(scene_file)!r})\n"
            "assert scene.objects and isinstance(scene, phongref.scene.Scene)\n"
            "print(json.dumps([nouns, sorted(sys.modules)]))\n")
    out = subprocess.run([sys.executable, "-W", "error", "-c", code], capture_output=True, text=True, check=True)
    nouns, loaded = (set(m) for m in json.loads(out.stdout.strip().splitlines()[-1]))
    assert "phongref.scene" in nouns and "phongref.loader" in loaded  # it did import and load
    for when, modules in (("import phongref.scene", nouns), ("phongref.load_scene", loaded)):
        engine = sorted(m for m in modules if m.split(".")[0] in ENGINE)
        assert not engine, f"{when} loaded {engine}"


def test05_the_architecture_doc_draws_these_layers():
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    rows = re.findall(r"^\| (\d+)(?: \((?:bottom|top)\))? \| ([^|]+) \|", text, flags=re.M)
    drawn = {int(n): tuple("phongref" if m == "phongref" else "phongref." + m.rstrip("/")
                           for m in re.findall(r"`([^`]+)`", cell)) for n, cell in rows}
    assert drawn == {i + 1: layer for i, layer in enumerate(LAYERS)}
