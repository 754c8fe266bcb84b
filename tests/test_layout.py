"""The repository's layout contract: one script per rule, found by the rule's name, and an import
graph without cycles in which no module imports a rule script (docs/development.md)."""
import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest
from rule_harness import REPO

PACKAGE = REPO / "workflow_scripts"


def rule_scripts() -> dict[str, str]:
    """{rule name: script path relative to the repository} from rules/*.smk."""
    found = {}
    for smk in sorted((REPO / "rules").glob("*.smk")):
        for m in re.finditer(r"^rule (\w+):\n(?:(?!^rule ).*\n)*?    script:\n        \"\.\./([^\"]+)\"", smk.read_text(),
                             re.M):
            found[m.group(1)] = m.group(2)
    return found


def module_name(path: Path) -> str:
    rel = path.relative_to(REPO).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imported_modules(path: Path, known: set[str]) -> set[str]:
    """workflow_scripts modules imported anywhere in ``path`` (function-level imports included)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        out.update(n for n in names if n in known)
    return out


def import_graph() -> dict[str, set[str]]:
    files = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    known = set(files)
    graph = {}
    for name, path in files.items():
        deps = imported_modules(path, known)
        # importing a.b also runs a/__init__: count only the module itself, not the packages
        graph[name] = {d for d in deps if d != name and not (files[d].name == "__init__.py")}
    return graph


def test_every_scripted_rule_runs_the_script_named_after_it():
    scripts = rule_scripts()
    assert len(scripts) >= 20, scripts
    wrong = {}
    for rule, script in scripts.items():
        stage, _, step = rule.partition("_")
        if script != f"workflow_scripts/{stage}/{step}.py" or not (REPO / script).is_file():
            wrong[rule] = script
    assert not wrong, wrong


def test_import_graph_has_no_cycles():
    graph = import_graph()
    state, cycles = {}, []

    def visit(node, stack):
        state[node] = "open"
        for dep in sorted(graph[node]):
            if state.get(dep) == "open":
                cycles.append(stack[stack.index(dep):] + [dep])
            elif dep not in state:
                visit(dep, stack + [dep])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert not cycles, cycles


def test_no_module_imports_a_rule_script():
    scripts = {s.removesuffix(".py").replace("/", ".") for s in rule_scripts().values()}
    graph = import_graph()
    offenders = {m: sorted(deps & scripts) for m, deps in graph.items() if deps & scripts}
    assert not offenders, offenders


@pytest.mark.parametrize("script", sorted(p.name for p in (REPO / "bench").glob("*.py")
                                          if p.name != "convergence.py"))
def test_every_bench_script_starts(script):
    # a bench is run by hand, rarely: its imports and command line must still work after a change
    # elsewhere (two benches used pre-layout module names for a while); --help runs none of it
    proc = subprocess.run([sys.executable, str(REPO / "bench" / script), "--help"], capture_output=True,
                          text=True, timeout=120, cwd=REPO)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "usage:" in proc.stdout
