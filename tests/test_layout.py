"""The layout of ``cosim/``: no import circle, lazy (function-level) imports included."""

from __future__ import annotations

import ast
from pathlib import Path

COSIM = Path(__file__).resolve().parents[1] / "cosim"


def _name(path: Path) -> str:
    """``plant.fmu`` for cosim/plant/fmu.py, ``plant`` for cosim/plant/__init__.py."""
    parts = path.relative_to(COSIM).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, modules: set[str]) -> set[str]:
    """The cosim modules ``path`` imports anywhere (top level, functions, TYPE_CHECKING),
    by dotted name below ``cosim``."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("cosim"):
            base = node.module.removeprefix("cosim").lstrip(".")  # type: ignore[union-attr]
            for a in node.names:  # "from cosim.plant import names" names a module
                sub = f"{base}.{a.name}" if base else a.name
                out.add(sub if sub in modules else base)
        elif isinstance(node, ast.Import):
            out |= {a.name.removeprefix("cosim.") for a in node.names
                    if a.name.startswith("cosim.")}
    return out & modules


def _circle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of ``graph`` (module -> modules it imports), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(m: str, path: list[str]) -> list[str] | None:
        state[m] = 1
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                return path[path.index(d):] + [d]
            if d not in state and (found := visit(d, [*path, d])):
                return found
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m, [m])):
            return found
    return None


def test_circle_finder_finds_a_circle() -> None:
    assert _circle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _circle({"a": {"b"}, "b": set()}) is None


def test_no_import_circle_in_cosim() -> None:
    files = {_name(p): p for p in COSIM.rglob("*.py") if p.stem != "__init__"}
    graph = {m: _imports(p, set(files)) - {m} for m, p in files.items()}
    assert graph["experiment"] >= {"master", "plant.isolation"}  # the graph is read
    assert graph["plant.maps"] >= {"plant.names"}
    assert _circle(graph) is None, " -> ".join(_circle(graph) or [])


def test_cosim_top_level_is_small_and_the_rest_in_packages_by_job() -> None:
    top = sorted(p.name for p in COSIM.glob("*.py"))
    assert len(top) <= 16, top
    for package in ("plant", "campaign", "fmi", "realtime"):
        assert (COSIM / package / "__init__.py").is_file(), package


def test_an_install_takes_every_package() -> None:
    """A non-editable install (``pip install .``) ships every package folder: the
    project's package list is found by setuptools, not written out by hand."""
    import tomllib

    import setuptools

    root = Path(__file__).resolve().parents[1]
    find = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = set(setuptools.find_packages(where=str(root), **find["packages"]["find"]))
    folders = {".".join(p.parent.relative_to(root).parts)
               for top in ("rmcmpc", "cosim", "plant_fmu")
               for p in (root / top).rglob("__init__.py")}
    assert folders and folders <= found, sorted(folders - found)
