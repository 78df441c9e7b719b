"""The product stands apart from its lab and its oracle: no module outside ``egocomp.lab`` imports
``egocomp.lab`` or the NumPy reference ``egocomp.reference``, directly or through another module.

The graph is read from the source with :mod:`ast`, so it sees every import, those inside functions
and under ``TYPE_CHECKING`` included, whether or not the code that holds it runs.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SOURCE = Path(__file__).resolve().parents[1] / "python"
FORBIDDEN = ("egocomp.lab", "egocomp.reference")


def _is_under(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def _modules(root: Path) -> dict[str, Path]:
    """Every module of the packages under ``root``, by dotted name."""
    found = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


def _imported(name: str, path: Path, known: set[str]) -> set[str]:
    """The known modules that ``name`` (the module in ``path``) imports, with their parent packages."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    targets = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            targets.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            module = ".".join([*base, *([node.module] if node.module else [])])
            targets.add(module)
            targets.update(f"{module}.{alias.name}" for alias in node.names)  # a submodule, if it is one
    out = set()
    for target in targets:
        parts = target.split(".")
        out.update(".".join(parts[:k]) for k in range(1, len(parts) + 1) if ".".join(parts[:k]) in known)
    out.discard(name)
    return out


def forbidden_paths(root: Path) -> dict[str, list[str]]:
    """For each product module that reaches a forbidden one, the import chain that does.

    Parameters
    ----------
    root : Path
        The directory that holds the ``egocomp`` package.

    Returns
    -------
    dict
        Module name → the chain of module names, from it to the forbidden module.
    """
    modules = _modules(root)
    known = set(modules)
    graph = {name: _imported(name, path, known) for name, path in modules.items()}
    product = [m for m in modules if not any(_is_under(m, f) for f in FORBIDDEN)]
    chains = {}
    for start in product:
        seen, stack = {start}, [[start]]
        while stack:
            chain = stack.pop()
            for nxt in sorted(graph[chain[-1]]):
                if any(_is_under(nxt, f) for f in FORBIDDEN):
                    chains.setdefault(start, [*chain, nxt])
                elif nxt not in seen:
                    seen.add(nxt)
                    stack.append([*chain, nxt])
    return chains


def test_no_product_module_imports_the_lab_or_the_reference():
    chains = forbidden_paths(SOURCE)
    assert not chains, "\n".join(" -> ".join(chain) for chain in chains.values())


def _package(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


@pytest.mark.parametrize(
    ("files", "chain"),
    [
        ({"egocomp/cli.py": "def main():\n    from .lab import commands\n"}, ["egocomp.cli", "egocomp.lab.commands"]),
        ({"egocomp/cli.py": "from . import lab\n"}, ["egocomp.cli", "egocomp.lab"]),
        ({"egocomp/cli.py": "import egocomp.reference\n"}, ["egocomp.cli", "egocomp.reference"]),
        (
            {"egocomp/cli.py": "from .io import files\n", "egocomp/io/files.py": "from ..lab.commands import x\n"},
            ["egocomp.cli", "egocomp.io.files", "egocomp.lab.commands"],
        ),
    ],
    ids=["relative-in-a-function", "from-package-import-lab", "absolute", "transitive"],
)
def test_the_walk_finds_an_import_of_the_lab(tmp_path, files, chain):
    base = {"egocomp/__init__.py": "", "egocomp/io/__init__.py": "", "egocomp/lab/__init__.py": ""}
    base |= {"egocomp/lab/commands.py": "from ..cli import main\n", "egocomp/reference.py": ""}
    root = _package(tmp_path, base | files)
    found = forbidden_paths(root)["egocomp.cli"]
    assert found[:-1] == chain[:-1]
    assert _is_under(chain[-1], found[-1])  # the module, or its package, which importing it imports
    assert "egocomp.lab.commands" not in forbidden_paths(root)  # the lab may import the product
