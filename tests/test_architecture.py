"""The import rules between the library's parts, read from the source with ``ast``:

    product      what ``jaxdenoise denoise`` runs; imports no evaluation, extension or training code
    evaluation   shapes, noise, metrics, baselines, pictures, the demo
    extensions   the paper's unregistered losses (Chamfer, the implicit vertex update)
    training     jaxdenoise/training/, which may use the product but never the pipeline

and, across the repository: the library imports neither ``experiments`` nor ``benchmarks``, the
experiments import no benchmark, no module uses another module's private names, and every
library module has its own test file.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from functools import lru_cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "jaxdenoise"

PRODUCT = {"__init__", "__main__", "cli", "options", "pipeline", "weights", "mesh", "io", "facet_graph", "coarsening",
           "noise_level",
           "graph", "patches", "features", "frame", "feast", "unet", "blend_bases", "vertex_update", "view", "filtering",
           "refinement",
           "routing"}
EVALUATION = {"datasets", "noise", "procedural", "scans", "metrics", "baselines", "render", "demo"}
EXTENSIONS = {"chamfer", "implicit_update"}
# The one product import of evaluation code: the demo command, loaded only when it runs.
ALLOWED = {("jaxdenoise.cli", "jaxdenoise.demo")}


def _module_name(path: Path) -> str:
    """The dotted name of a file of this repository (or of a probe under a temporary root, which
    the file's own ``root.txt`` names)."""
    root = ROOT if path.is_relative_to(ROOT) else next(p for p in path.parents if (p / "root.txt").is_file())
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _sources(*folders: str) -> list[Path]:
    return sorted(p for folder in folders for p in (ROOT / folder).rglob("*.py") if "__pycache__" not in p.parts)


def _is_module(dotted: str) -> bool:
    """Whether ``dotted`` names a module or package of this repository."""
    path = ROOT.joinpath(*dotted.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


@lru_cache(maxsize=None)
def _parsed(path: Path) -> ast.Module:
    return ast.parse(path.read_text(), filename=str(path))


def _from_base(path: Path, node: ast.ImportFrom) -> str:
    """The module of ``from ... import``, relative imports resolved."""
    if not node.level:
        return node.module or ""
    name = _module_name(path)
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    anchor = package[: len(package) - node.level + 1]
    return ".".join(anchor + ([node.module] if node.module else []))


def _imports(path: Path) -> list[tuple[str, list[str], int]]:
    """``(module, imported names, line)`` of every import in the file, at any depth (lazy imports
    inside functions count); ``from P import m`` of a module ``m`` of this repository also counts
    as importing ``P.m``."""
    out = []
    for node in ast.walk(_parsed(path)):
        if isinstance(node, ast.Import):
            out += [(alias.name, [], node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _from_base(path, node)
            names = [alias.name for alias in node.names]
            out.append((base, names, node.lineno))
            out += [(f"{base}.{n}", [], node.lineno) for n in names if _is_module(f"{base}.{n}")]
    return out


def _imported_modules(path: Path) -> set[str]:
    return {module for module, _, _ in _imports(path)}


def _within(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def _library_modules() -> dict[str, Path]:
    """``jaxdenoise.X`` and ``jaxdenoise.training.X`` -> their files."""
    return {_module_name(p): p for p in _sources("jaxdenoise")}


def test_every_library_module_is_in_one_part():
    top = {p.stem for p in PACKAGE.glob("*.py")}
    assert top == PRODUCT | EVALUATION | EXTENSIONS, "classify new modules here: " + ", ".join(
        sorted(top ^ (PRODUCT | EVALUATION | EXTENSIONS)))
    assert not PRODUCT & EVALUATION and not PRODUCT & EXTENSIONS and not EVALUATION & EXTENSIONS
    assert (PACKAGE / "training" / "__init__.py").is_file()


def test_the_product_imports_no_evaluation_extension_or_training_code():
    forbidden = {f"jaxdenoise.{m}" for m in EVALUATION | EXTENSIONS}
    problems = []
    for name in sorted(PRODUCT):
        path = PACKAGE / f"{name}.py"
        module = _module_name(path)
        for imported in sorted(_imported_modules(path)):
            bad = imported in forbidden or _within(imported, "jaxdenoise.training")
            if bad and (module, imported) not in ALLOWED:
                problems.append(f"{module} imports {imported}")
    assert not problems, problems


def test_the_training_code_never_imports_the_pipeline():
    problems = [f"{_module_name(p)} imports {m}" for p in _sources("jaxdenoise/training")
                for m in sorted(_imported_modules(p)) if _within(m, "jaxdenoise.pipeline")]
    assert not problems, problems


@pytest.mark.parametrize("folder, forbidden", [("jaxdenoise", ("experiments", "benchmarks")),
                                               ("experiments", ("benchmarks",))])
def test_the_library_imports_no_experiment_or_benchmark_and_the_experiments_no_benchmark(folder, forbidden):
    problems = [f"{_module_name(p)} imports {m}" for p in _sources(folder) for m in sorted(_imported_modules(p))
                if any(_within(m, f) for f in forbidden)]
    assert not problems, problems


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _private_uses(path: Path) -> list[str]:
    """``from X import _name`` and ``alias._name`` on an imported module ``alias``, for any module
    other than the file's own (dunder names are public)."""
    own = _module_name(path)
    found, aliases = [], {}
    for module, names, line in _imports(path):
        found += [f"line {line}: from {module} import {n}" for n in names if _private(n) and module != own]
    tree = _parsed(path)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                # ``import a.b`` binds ``a``; ``import a.b as m`` binds ``m`` to ``a.b``.
                aliases[alias.asname or alias.name.split(".")[0]] = alias.name if alias.asname else alias.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom):
            base = _from_base(path, node)
            for alias in node.names:
                if _is_module(f"{base}.{alias.name}"):
                    aliases[alias.asname or alias.name] = f"{base}.{alias.name}"
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and _private(node.attr) and isinstance(node.value, ast.Name)
                and node.value.id in aliases and aliases[node.value.id] != own):
            found.append(f"line {node.lineno}: {node.value.id}.{node.attr} ({aliases[node.value.id]})")
    return found


def test_no_module_uses_another_modules_private_names():
    problems = [f"{_module_name(p)} {use}" for p in _sources("jaxdenoise", "experiments", "benchmarks")
                for use in _private_uses(p)]
    assert not problems, problems


def test_every_library_module_has_its_own_test_file():
    # The package files (__init__, __main__) are tested where they act: the lazy import below,
    # ``python -m jaxdenoise`` in test_cli.
    expected = []
    for module in _library_modules():
        parts = module.split(".")[1:]
        if not parts or parts[-1] == "__main__":
            continue
        if parts[0] == "training":
            if len(parts) == 1:
                continue
            expected.append(f"test_training_{parts[1]}.py")
        else:
            expected.append(f"test_{parts[0]}.py")
    missing = sorted(name for name in expected if not (ROOT / "tests" / name).is_file())
    assert len(expected) > 25 and not missing, missing


def test_the_rules_see_imports_and_private_uses(tmp_path):
    # The checks above can fail: they find what they look for in a module written to break them
    # (under a temporary root, as jaxdenoise/probe.py).
    (tmp_path / "root.txt").write_text("")
    (tmp_path / "jaxdenoise").mkdir()
    probe = tmp_path / "jaxdenoise" / "probe.py"
    probe.write_text("def f():\n    from jaxdenoise import metrics\n    from .training import loop\n"
                     "    from jaxdenoise.vertex_update import _iterate\n    import jaxdenoise.unet as u\n"
                     "    from . import feast\n    return u._head, metrics.__name__, feast._summed, loop.train\n")
    assert _module_name(probe) == "jaxdenoise.probe"
    assert {"jaxdenoise.metrics", "jaxdenoise.training", "jaxdenoise.training.loop",
            "jaxdenoise.feast"} <= _imported_modules(probe)
    uses = _private_uses(probe)
    assert [u.split(": ")[1] for u in uses] == ["from jaxdenoise.vertex_update import _iterate",
                                                "u._head (jaxdenoise.unet)", "feast._summed (jaxdenoise.feast)"]


def test_importing_the_package_does_not_import_jax():
    code = "import jaxdenoise, sys; assert 'jax' not in sys.modules, sorted(m for m in sys.modules if 'jax' in m)"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)  # its errors show in the report


def test_the_package_s_lazy_names_come_from_product_modules_only():
    # jaxdenoise/__init__.py loads its names by string (import_module), which the ast checks above
    # cannot see: its table must name product modules only.
    import jaxdenoise

    assert {module for module in jaxdenoise._EXPORTS.values()} <= PRODUCT, jaxdenoise._EXPORTS
    for name in jaxdenoise.__all__:
        assert getattr(jaxdenoise, name) is not None
