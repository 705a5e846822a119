"""The import graph points one way: core types -> library -> experiments -> CLI, without cycles."""

import ast
from pathlib import Path

import piezotrack

ROOT = Path(piezotrack.__file__).parent


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> set[str]:
    """The piezotrack modules ``path`` imports at module level or in functions (not under TYPE_CHECKING)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = set()

    def visit(node, typing_only=False):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            typing_only = True
        if not typing_only:
            if isinstance(node, ast.Import):
                found.update(a.name for a in node.names if a.name.startswith("piezotrack"))
            elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("piezotrack"):
                found.add(node.module)
                found.update(f"{node.module}.{a.name}" for a in node.names)
        for child in ast.iter_child_nodes(node):
            visit(child, typing_only)

    visit(tree)
    return found


def graph() -> dict[str, set[str]]:
    files = {module_name(p): p for p in ROOT.rglob("*.py")}
    return {name: {m for m in imports(path) if m in files and m != name} for name, path in files.items()}


def test_the_library_never_imports_the_cli_or_the_experiments():
    bad = {
        (name, dep)
        for name, deps in graph().items()
        for dep in deps
        # piezotrack.sweep runs experiment stages at scale: it sits with the experiments, above the library
        if not name.startswith(("piezotrack.cli", "piezotrack.experiments", "piezotrack.sweep", "piezotrack.__main__"))
        and dep.startswith(("piezotrack.cli", "piezotrack.experiments"))
    }
    assert not bad, sorted(bad)
    experiments_to_cli = {
        (n, d)
        for n, deps in graph().items()
        if n.startswith("piezotrack.experiments")
        for d in deps
        if d.startswith("piezotrack.cli")
    }
    assert not experiments_to_cli, sorted(experiments_to_cli)


def test_no_import_cycles():
    g = graph()
    # a package's __init__ importing its own submodules is not a cycle of concern
    g = {
        n: {d for d in deps if not (n + ".").startswith(d + ".") and not d.startswith(n + ".")} for n, deps in g.items()
    }
    state, stack, cycles = {}, [], []

    def walk(node):
        state[node] = "open"
        stack.append(node)
        for dep in sorted(g.get(node, ())):
            if state.get(dep) == "open":
                cycles.append(stack[stack.index(dep) :] + [dep])
            elif dep not in state:
                walk(dep)
        stack.pop()
        state[node] = "done"

    for node in sorted(g):
        if node not in state:
            walk(node)
    assert not cycles, cycles


def test_the_check_sees_an_import():
    """The graph is not empty by mistake: the CLI's options module imports its checks."""
    assert "piezotrack.cli.checks" in graph()["piezotrack.cli.options"]
