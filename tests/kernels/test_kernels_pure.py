"""kernels/ stays pure: no jax.jit inside, no import of reconfig (STYLE.md)."""

import ast

import pytest

from tests.paths import ROOT

KERNELS = sorted((ROOT / "kernels").rglob("*.py"))


@pytest.mark.parametrize("path", KERNELS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_kernel_module_is_pure(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            assert not any(a.name.split(".")[0] == "reconfig" for a in node.names), path
        if isinstance(node, ast.ImportFrom):
            assert (node.module or "").split(".")[0] != "reconfig", path
            assert not (node.module == "jax" and any(a.name == "jit" for a in node.names)), path
        if isinstance(node, ast.Attribute) and node.attr == "jit":
            raise AssertionError(f"{path.name}:{node.lineno} uses jit; jit belongs to the driver")
