"""The house rules that keep the code readable: layering, no cycles, small functions."""

import ast
import subprocess
import sys
from pathlib import Path

from .conftest import ROOT

LINT_IMPORTS = str(Path(sys.executable).parent / "lint-imports")  # this venv's console script


def test_layers_import_only_downward_and_no_cycles():
    run = subprocess.run([LINT_IMPORTS], capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    assert "2 kept, 0 broken" in run.stdout


def _sources():
    return sorted(
        p for d in ("rlctl", "experiments", "hydra_plugins") for p in (ROOT / d).rglob("*.py")
    )


def test_no_function_over_80_lines_and_no_file_over_400():
    too_long = []
    for path in _sources():
        text = path.read_text()
        if text.count("\n") > 400:
            too_long.append(f"{path}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1
                if n > 80:
                    too_long.append(f"{path}:{node.lineno} {node.name}: {n} lines")
    assert not too_long, too_long


def test_imports_inside_functions_say_why():
    """An import inside a function avoids a heavy optional dependency, and says so."""
    unexplained = []
    for path in sorted((ROOT / "rlctl").rglob("*.py")):
        lines = path.read_text().splitlines()
        for node in ast.walk(ast.parse("\n".join(lines))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                for inner in ast.walk(node):
                    if isinstance(inner, ast.Import | ast.ImportFrom):
                        row = inner.lineno - 2  # one comment may head a block of imports
                        while lines[row].strip().startswith(("from ", "import ")):
                            row -= 1
                        if not lines[row].strip().startswith("#"):
                            unexplained.append(f"{path}:{inner.lineno}")
    assert not unexplained, unexplained
