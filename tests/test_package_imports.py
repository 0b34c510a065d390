"""The package map, enforced: every module of each package imports only the packages it may.

ARCHITECTURE.md's table as data. Every import statement of every module counts, at module level
or inside a function (the CLI imports its heavy parts lazily), and under TYPE_CHECKING too: a
layer that needs another's types depends on it. ``thinkbot`` itself (the version) and the shared
vocabulary leaf (``thinkbot.vocabulary``) may be imported by anyone.
"""

from __future__ import annotations

import ast
import importlib.util
import tomllib
from pathlib import Path

import pytest

# package -> the packages of ours it may import (besides itself and the leaves below).
ALLOWED: dict[str, frozenset[str]] = {
    "client": frozenset(),
    "vocabulary": frozenset(),
    "sim": frozenset(),
    "alfred": frozenset({"sim"}),
    "models": frozenset({"client"}),
    "service": frozenset({"client", "models"}),
    "agent": frozenset({"client", "sim"}),
    "lab": frozenset({"client", "models", "sim", "alfred"}),
    "cli": frozenset({"client", "sim", "alfred", "models", "service", "agent", "lab"}),
}
LEAVES = frozenset({"", "vocabulary"})  # "" = the thinkbot package itself (__version__)
REPO = Path(__file__).resolve().parents[1]

# (package, imported package) -> the modules of the package allowed that import; absent = all.
# The agent reaches GridHome only through its embodiment adapter (agent/gridhome.py): the
# executor, its beliefs and handlers never import the simulator. Besides the adapter: episode
# construction and scoring build and score GridHome episodes, the trace and its viewer record
# and draw the world's truth for people (never read back by the agent), and the mapper builds
# the map with the class the localizer's training data is built with (sim.mapping).
ONLY_FROM: dict[tuple[str, str], frozenset[str]] = {
    ("agent", "sim"): frozenset(
        {
            "thinkbot.agent.gridhome",
            "thinkbot.agent.episodes",
            "thinkbot.agent.evaluation",
            "thinkbot.agent.trace",
            "thinkbot.agent.viewer",
            "thinkbot.agent.mapper",
        }
    ),
}


def package_of(module: str) -> str | None:
    """``thinkbot.sim.world`` -> ``sim``; ``thinkbot`` -> ""; not ours -> None."""
    if module == "thinkbot":
        return ""
    if not module.startswith("thinkbot."):
        return None
    return module.split(".")[1]


def imported_modules(module: str, source: str, *, is_package: bool) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``source``, relative ones resolved."""
    out: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                base = base[: len(base) - node.level + (1 if is_package else 0)]
                name = ".".join([*base, node.module] if node.module else base)
            else:
                name = node.module or ""
            out.append((node.lineno, name))
            if name == "thinkbot":  # `from thinkbot import sim` imports the package sim
                out += [
                    (node.lineno, f"thinkbot.{a.name}") for a in node.names if a.name in ALLOWED
                ]
    return sorted(out)


def modules_of(package: str) -> list[tuple[str, Path]]:
    """(module name, file) of every module of ``thinkbot.<package>``, found where Python
    finds it (the package-dir mapping puts sim/ at thinkbot.sim); [] when it does not exist."""
    spec = importlib.util.find_spec(f"thinkbot.{package}")
    if spec is None or spec.origin is None:
        return []
    if not spec.submodule_search_locations:  # a single module, e.g. thinkbot/vocabulary.py
        return [(f"thinkbot.{package}", Path(spec.origin))]
    root = Path(next(iter(spec.submodule_search_locations)))
    out = []
    for path in sorted(root.rglob("*.py")):
        parts = [*path.relative_to(root).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out.append((".".join(["thinkbot", package, *parts]), path))
    return out


def violations(package: str, modules: list[tuple[str, Path]]) -> list[str]:
    """Every import of a package of ours that ``package``'s modules may not make."""
    allowed = ALLOWED[package] | LEAVES | {package}
    found: list[str] = []
    for module, path in modules:
        source = path.read_text()
        for line, name in imported_modules(module, source, is_package=path.name == "__init__.py"):
            target = package_of(name)
            if target is None:
                continue
            if target not in allowed:
                found.append(f"{path}:{line}: {module} imports {name}")
                continue
            only = ONLY_FROM.get((package, target))
            if only is not None and module not in only:
                found.append(f"{path}:{line}: {module} imports {name} (only {sorted(only)} may)")
    return found


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_package_imports_only_what_the_map_allows(package: str) -> None:
    modules = modules_of(package)
    if not modules:
        # Only the vocabulary leaf may be missing (it lands with its own change).
        assert package == "vocabulary", f"thinkbot.{package} has no modules"
        pytest.skip("thinkbot.vocabulary does not exist yet")
    assert violations(package, modules) == []


def test_every_package_of_ours_is_on_the_map() -> None:
    """A new package gets a row in ALLOWED (and in ARCHITECTURE.md), not a free pass."""
    config = tomllib.loads((REPO / "pyproject.toml").read_text())
    listed = {
        name.split(".")[1] for name in config["tool"]["setuptools"]["packages"] if "." in name
    }
    inside = {p.parent.name for p in (REPO / "thinkbot").glob("*/__init__.py")}
    assert listed | inside <= set(ALLOWED), f"not on the map: {(listed | inside) - set(ALLOWED)}"


def test_nothing_imports_the_cli() -> None:
    assert [pkg for pkg, deps in ALLOWED.items() if "cli" in deps] == []


def test_the_scan_catches_a_forbidden_import(tmp_path: Path) -> None:
    """The checker itself can fail: a simulator module that imports the agent, a lazy import
    of the service inside a function and a from-thinkbot import; its own package and a
    relative import pass."""
    (tmp_path / "__init__.py").write_text("from . import world\n")
    (tmp_path / "world.py").write_text(
        "from thinkbot.agent.executor import Executor\n"
        "def later():\n"
        "    import thinkbot.service\n"
        "from thinkbot import models, __version__\n"
        "from thinkbot.sim import world\n"
    )
    modules = [
        ("thinkbot.sim", tmp_path / "__init__.py"),
        ("thinkbot.sim.world", tmp_path / "world.py"),
    ]
    found = [f.split(": ", 1)[1] for f in violations("sim", modules)]
    assert found == [
        "thinkbot.sim.world imports thinkbot.agent.executor",
        "thinkbot.sim.world imports thinkbot.service",
        "thinkbot.sim.world imports thinkbot.models",
    ]
