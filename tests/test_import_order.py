"""Imports run one way: envs -> data -> resets -> agents -> irl -> experiment -> run.

Every `import` of every module under guitar_jax/ (function-local ones too) is read with `ast`: a
module may import from its own level or a lower one only. The config schema, paths, types and the
other leaf helpers sit below envs; the package's face (guitar_jax/__init__.py) sits on top.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "guitar_jax"

# Module prefixes by level, lowest first; a module takes the level of its longest matching prefix.
LEVELS = [
    ("leaf", ["guitar_jax.config", "guitar_jax.paths", "guitar_jax.types", "guitar_jax.version", "guitar_jax.nets",
              "guitar_jax.optim", "guitar_jax.policy", "guitar_jax.checkpoint", "guitar_jax.plots", "guitar_jax.run_log",
              "guitar_jax.brax_compat", "guitar_jax._quiet_import", "guitar_jax._xla_flags",
              "guitar_jax.experts.recipes", "guitar_jax.stats", "guitar_jax.score_format"]),
    ("envs", ["guitar_jax.envs"]),
    ("data", ["guitar_jax.data"]),
    ("resets", ["guitar_jax.resets"]),
    ("agents", ["guitar_jax.agents", "guitar_jax.evaluate"]),
    ("irl", ["guitar_jax.irl", "guitar_jax.experts"]),
    ("experiment", ["guitar_jax.experiment"]),
    ("run", ["guitar_jax.run", "guitar_jax.compare", "guitar_jax.render", "guitar_jax.experiments"]),
    ("face", ["guitar_jax"]),
]


def level(module: str) -> int:
    best, found = -1, None
    for rank, (_, prefixes) in enumerate(LEVELS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best:
                best, found = len(prefix), rank
    if found is None:
        raise AssertionError(f"{module} has no level in tests/test_import_order.py LEVELS; give it one")
    return found


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def is_module(name: str) -> bool:
    path = PACKAGE.parent.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def imported_modules(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every guitar_jax module that `path` imports."""
    me = module_name(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else []))
            for a in node.names:  # `from pkg import sub` imports the submodule pkg.sub
                out.append((node.lineno, f"{base}.{a.name}" if is_module(f"{base}.{a.name}") else base))
    return [(line, name) for line, name in out if name == "guitar_jax" or name.startswith("guitar_jax.")]


MODULES = sorted(PACKAGE.rglob("*.py"))


def upward_imports(path: Path) -> list[str]:
    me = module_name(path)
    mine = level(me)
    return [f"{path.relative_to(PACKAGE.parent)}:{line} ({LEVELS[mine][0]}) imports {name} ({LEVELS[level(name)][0]})"
            for line, name in imported_modules(path) if level(name) > mine]


def test_every_module_has_a_level():
    for path in MODULES:
        level(module_name(path))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_imports_a_module_above_it(path):
    assert upward_imports(path) == []


def test_the_levels_are_read_as_written():
    """The checker itself: a reversed import is seen, an import within a level or downwards is not."""
    assert level("guitar_jax.envs.wrapper") < level("guitar_jax.data.format") < level("guitar_jax.resets")
    assert level("guitar_jax.resets") < level("guitar_jax.agents.sac") < level("guitar_jax.irl.loop")
    assert level("guitar_jax.irl.loop") < level("guitar_jax.experiment") < level("guitar_jax.run")
    assert level("guitar_jax.config.schema") < level("guitar_jax.envs") and level("guitar_jax") > level("guitar_jax.run")
