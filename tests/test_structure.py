"""The package's shape: the pipeline's stages as subpackages, no import cycles, no module too large."""

import ast
from pathlib import Path

import networkx as nx

PKG = Path(__file__).resolve().parents[1] / "src" / "sdfjoint"
STAGES = ("io", "rig", "solid", "grid", "joints", "carving", "mesh", "checks", "tools")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, name: str) -> set[str]:
    """Modules of sdfjoint that ``path`` imports anywhere (functions' lazy imports too)."""
    is_pkg = path.name == "__init__.py"
    here = name.split(".") if is_pkg else name.split(".")[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "sdfjoint":
                continue
            for a in node.names:  # `from . import x` imports the module x
                out.add(f"{mod}.{a.name}" if (PKG.parent / (f"{mod}.{a.name}".replace(".", "/") + ".py")).exists()
                        else mod)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.split(".")[0] == "sdfjoint")
    return out


def _graph() -> nx.DiGraph:
    g = nx.DiGraph()
    for path in PKG.rglob("*.py"):
        name = _module_name(path)
        g.add_node(name)
        for m in _imports(path, name):
            if m != name and not name.startswith(m + "."):  # a module's own package runs first anyway
                g.add_edge(name, m)
    return g


def test_no_import_cycles():
    cycles = list(nx.simple_cycles(_graph()))
    assert cycles == [], cycles


def test_no_module_over_700_lines():
    big = {str(p.relative_to(PKG)): n for p in PKG.rglob("*.py") if (n := len(p.read_text().splitlines())) > 700}
    assert big == {}


def test_the_stages_are_subpackages_and_the_top_level_is_small():
    assert all((PKG / s / "__init__.py").exists() for s in STAGES)
    top = sorted(p.name for p in PKG.glob("*.py"))
    assert len(top) <= 12, top
    # kernels are private and sit beside their stage, never at the top
    assert not [t for t in top if t.endswith("_kernels.py")]
