"""The package's layout: imports run one way, from the command line down to the shared helpers, and the
tests mirror the source tree."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "genima"
TESTS = Path(__file__).resolve().parent
#: Tests of repository files that are not Python modules, and the file each tests.
REPOSITORY_TESTS = {"test_docker.py": "Dockerfile"}

#: Lowest first. A package may import its own layer's shared helpers and anything below it; the two training
#: stages (control, diffusion) know nothing of each other.
LAYERS: list[set[str]] = [
    {"errors", "constants", "__init__"},
    {"log", "gl", "seeding", "camera", "signals"},
    {"fileio", "config"},
    {"identity", "workers"},
    {"data"},
    {"training"},
    {"sim"},
    {"rig"},
    {"lerobot"},
    {"targets"},
    {"control", "diffusion"},
    {"agents"},
    {"serve"},
    {"evaluate"},
    {"report"},
    {"bench", "quickstart", "repro"},
    {"sections"},
    {"ablations"},
    {"cli"},
    {"__main__"},
]
LEVEL = {name: i for i, layer in enumerate(LAYERS) for name in layer}


def _imports() -> set[tuple[str, str, str]]:
    """(importing file, its top-level part, imported top-level part) for every ``genima.*`` import, lazy ones
    inside functions included."""
    found = set()
    for path in SRC.rglob("*.py"):
        part = path.relative_to(SRC).parts[0].removesuffix(".py")
        for node in ast.walk(ast.parse(path.read_text())):
            names = [node.module] if isinstance(node, ast.ImportFrom) and node.module else (
                [a.name for a in node.names] if isinstance(node, ast.Import) else [])
            for name in names:
                if name == "genima" or name.startswith("genima."):
                    target = name.split(".")[1] if "." in name else "__init__"
                    if target != part:
                        found.add((str(path.relative_to(SRC)), part, target))
    return found


def test_every_part_of_the_package_has_a_layer() -> None:
    parts = {p.relative_to(SRC).parts[0].removesuffix(".py") for p in SRC.iterdir()
             if p.suffix == ".py" or (p.is_dir() and (p / "__init__.py").exists())}
    assert parts == set(LEVEL), f"unlayered: {sorted(parts - set(LEVEL))}; gone: {sorted(set(LEVEL) - parts)}"


def test_imports_run_one_way_down() -> None:
    upward = sorted(f"{file} imports genima.{target}" for file, part, target in _imports()
                    if LEVEL[target] > LEVEL[part] or (LEVEL[target] == LEVEL[part] and part not in LAYERS[1]
                                                       | LAYERS[0] and target not in LAYERS[0] | LAYERS[1]))
    assert not upward, "imports that point up or sideways:\n" + "\n".join(upward)


def test_tests_mirror_the_source_tree() -> None:
    """Every ``tests/<path>/test_<name>[_<aspect>].py`` tests ``src/genima/<path>/<name>.py`` (``test_init``: the
    package ``<path>`` itself)."""
    orphans = []
    for test in TESTS.rglob("test_*.py"):
        rel = test.relative_to(TESTS)
        if str(rel) in REPOSITORY_TESTS and (SRC.parents[1] / REPOSITORY_TESTS[str(rel)]).is_file():
            continue
        name = rel.name.removeprefix("test_").removesuffix(".py")
        folder = SRC.joinpath(*rel.parts[:-1])
        modules = {p.stem for p in folder.glob("*.py") if p.stem != "__init__"} | {"init"}
        if not folder.is_dir() or not any(name == m or name.startswith(m + "_") for m in modules):
            orphans.append(str(rel))
    assert not orphans, f"tests without a source module: {sorted(orphans)}"
