"""The layering of the code, read from its imports (nothing is imported or run here).

- The package directions (docs/DESIGN.md, "Shape"): continuation/
  and solvers/ (generic numerics) import nothing of the channel or of the user's verbs;
  channel/ (the physics) imports no verb; benchmarks import no test module.
- No import circles among the modules of our packages, counting every import statement
  (module-level and function-local alike: a local import that closes a circle is still a
  circle, only deferred).
- No module imports another module's private names (`from x import _name`, `x._name`):
  what a module shares is public, so that it can be found, documented and kept.
- The layers: the analysis modules of bifurc never import its command line or its scenes,
  and the scenes never import the command line.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("bifurc", "channel", "continuation", "solvers")
# checked for private imports too (they import our packages but are not packages)
SCRIPTS = ("benchmarks",)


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


def module_name(path):
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules():
    return {module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def _package_of(name, path):
    return name if path.name == "__init__.py" else name.rpartition(".")[0]


def imports(name, path, known):
    """(imported module, names taken from it, line) for every import statement of `path`
    that reaches one of our modules (`known`); a name that is itself a module of ours is
    an import of that module."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name in known:
                    yield alias.name, [], node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = _package_of(name, path).split(".")
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target not in known:
                continue
            taken = []
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                if sub in known:
                    yield sub, [], node.lineno
                else:
                    taken.append(alias.name)
            if taken:
                yield target, taken, node.lineno


def import_graph():
    known = modules()
    return {name: {t for t, _, _ in imports(name, path, known) if t != name}
            for name, path in known.items()}


def circles(graph):
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_circles():
    found = circles(import_graph())
    assert not found, "import circles: " + "; ".join(" <-> ".join(c) for c in found)


def test_circle_finder_sees_a_deferred_circle():
    # the check itself: a circle closed by a function-local import is found
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert circles({"a": {"b"}, "b": set()}) == []


def private_imports():
    known = modules()
    files = dict(known)
    for folder in SCRIPTS:
        for p in sorted((ROOT / folder).rglob("*.py")):
            files[f"{folder}.{p.stem}"] = p
    found = []
    for name, path in files.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        module_aliases = {}
        for target, taken, line in imports(name, path, known):
            for t in taken:
                if t.startswith("_") and not t.startswith("__"):
                    found.append(f"{path.relative_to(ROOT)}:{line}: from {target} import {t}")
        for node in ast.walk(tree):        # modules of ours bound to a name: import x.y as z, from x import y
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name in known:
                        module_aliases[alias.asname or alias.name] = alias.name
            elif isinstance(node, ast.ImportFrom) and node.module:
                for alias in node.names:
                    full = f"{node.module}.{alias.name}"
                    if full in known:
                        module_aliases[alias.asname or alias.name] = full
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and node.attr.startswith("_")
                    and not node.attr.startswith("__")):
                chain, v = [node.attr], node.value
                while isinstance(v, ast.Attribute):
                    chain.append(v.attr)
                    v = v.value
                if isinstance(v, ast.Name) and v.id in module_aliases:
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno}: "
                                 f"{'.'.join([v.id] + chain[::-1])}")
    return found


def test_no_private_names_cross_modules():
    found = private_imports()
    assert not found, "private names used across modules:\n  " + "\n  ".join(found)


def test_the_analysis_does_not_import_the_command_line_or_the_scenes():
    graph = import_graph()
    cli = {m for m in graph if m == "bifurc.cli" or m.startswith("bifurc.cli.")}
    scenes = {m for m in graph if m == "bifurc.scenes" or m.startswith("bifurc.scenes.")}
    wrong = []
    for m, targets in graph.items():
        if m in cli or m == "bifurc.__main__":       # `python -m bifurc` is the command line
            continue
        for t in targets:
            if t in cli or (t in scenes and m not in scenes):
                wrong.append(f"{m} -> {t}")
    assert not wrong, "layer violations: " + ", ".join(sorted(wrong))
