"""protocol/ imports nothing else of the project and does no I/O of its own (checked by ast)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[2] / "protocol"
SOURCES = sorted(PKG.glob("*.py"))
FORBIDDEN_PACKAGES = {"emulator", "firmware", "hostplant"}
#: Modules that would let protocol/ reach the OS, the wall clock or an unsafe wire format.
FORBIDDEN_MODULES = {
    "os",
    "sys",
    "io",
    "socket",
    "serial",
    "subprocess",
    "pathlib",
    "shutil",
    "time",
    "datetime",
    "pickle",
    "marshal",
    "shelve",
    "tempfile",
    "random",
}
FORBIDDEN_CALLS = {"open", "print", "input", "exec", "eval", "__import__"}


def _imports(tree: ast.AST) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def test_purity_package_has_modules_to_check() -> None:
    assert {p.stem for p in SOURCES} >= {"pec", "frames", "buspirate", "pcap", "vcd"}


@pytest.mark.parametrize("path", SOURCES, ids=[p.name for p in SOURCES])
def test_purity_module_imports_no_project_package_or_io_module(path: Path) -> None:
    names = _imports(ast.parse(path.read_text(encoding="utf-8")))
    assert not names & FORBIDDEN_PACKAGES, names & FORBIDDEN_PACKAGES
    assert not names & FORBIDDEN_MODULES, names & FORBIDDEN_MODULES


@pytest.mark.parametrize("path", SOURCES, ids=[p.name for p in SOURCES])
def test_purity_module_calls_no_io_builtin(path: Path) -> None:
    calls = {
        n.func.id
        for n in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)
    }
    assert not calls & FORBIDDEN_CALLS, calls & FORBIDDEN_CALLS


def test_purity_checker_detects_a_forbidden_import() -> None:
    assert _imports(ast.parse("from emulator.bus import x\nimport os.path")) == {"emulator", "os"}
