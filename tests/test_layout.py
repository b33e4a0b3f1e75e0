"""The package layout's import directions (DESIGN.md, "Layout as the toolkit grows"):
continuation/ and solvers/ (generic numerics) import nothing of the channel or of the
user's verbs; channel/ (the physics) imports no verb; benchmarks import no test module."""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = {"continuation": {"channel", "bifurc", "solvers"}, "solvers": {"channel", "bifurc"},
             "channel": {"bifurc"}, "benchmarks": {"tests", "conftest", "taylor"}}


def imported_packages(path):
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_import_directions(package):
    files = sorted((ROOT / package).rglob("*.py"))
    assert files
    bad = {str(f.relative_to(ROOT)): sorted(imported_packages(f) & FORBIDDEN[package]) for f in files}
    bad = {k: v for k, v in bad.items() if v}
    if package == "benchmarks":         # nor any tests/ module by name (pytest's sys.path trick)
        tests = {p.stem for p in (ROOT / "tests").glob("*.py")}
        for f in files:
            hit = sorted(imported_packages(f) & tests)
            if hit:
                bad[str(f.relative_to(ROOT))] = hit
    assert not bad, bad
