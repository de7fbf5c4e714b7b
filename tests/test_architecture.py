"""The layers of the package (docs/architecture.md): every import of a module, at its top or inside
a function, goes to its own layer or one below, and no two modules import each other in a cycle."""
import ast
from pathlib import Path

PACKAGE = Path(__file__).parents[1] / "monolithic_fsi"
LAYERS = [  # lowest first: a module imports only from its own layer or those above in this list
    ("errors", "io", "progress", "params", "tables", "loading", "geometry", "metrics"),
    ("fluid", "wall"),
    ("coupling",),
    ("scene", "build", "results", "run", "quantities", "preflight", "provenance"),
    ("studies", "dynamics"),
    ("plots", "reports", "outputs", "fields"),
    ("commands", "__main__", "__init__"),
]


def modules() -> dict[str, Path]:
    return {".".join(p.relative_to(PACKAGE).with_suffix("").parts): p for p in PACKAGE.rglob("*.py")}


def layer(module: str) -> int:
    top = module.split(".")[0]
    for i, names in enumerate(LAYERS):
        if top in names:
            return i
    raise AssertionError(f"module {module} is in no layer of docs/architecture.md")


def imports(module: str, path: Path) -> set[str]:
    """The package modules that ``module`` imports anywhere (absolute names without the package)."""
    package = module.split(".")[:-1]  # the package of the module (of itself for an __init__)
    out = set()
    known = modules()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package[:len(package) - node.level + 1] if node.level > 1 else package
            target = base + (node.module.split(".") if node.module else [])
            names = [".".join(target + [a.name]) for a in node.names]
            cands = [n for n in names if n in known] or [".".join(target)]
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("monolithic_fsi"):
            cands = [node.module.split(".", 1)[1]] if "." in node.module else ["__init__"]
        elif isinstance(node, ast.Import):
            cands = [a.name.split(".", 1)[1] for a in node.names if a.name.startswith("monolithic_fsi.")]
        else:
            continue
        for c in cands:
            c = c if c in known else f"{c}.__init__" if f"{c}.__init__" in known else c
            if c and c != module:
                out.add(c)
    return out


def test_every_module_imports_downwards_only():
    bad = []
    for module, path in modules().items():
        for target in imports(module, path):
            if layer(target) > layer(module):
                bad.append(f"{module} (layer {layer(module)}) imports {target} (layer {layer(target)})")
    assert not bad, "\n".join(sorted(bad))


def test_no_import_cycle():
    graph = {m: imports(m, p) for m, p in modules().items()}
    state: dict[str, int] = {}
    cycles = []

    def visit(m, stack):
        state[m] = 1
        for t in graph.get(m, ()):
            if state.get(t) == 1:
                cycles.append(" -> ".join(stack[stack.index(t):] + [t]) if t in stack else f"{m} -> {t}")
            elif t in graph and state.get(t) is None:
                visit(t, stack + [t])
        state[m] = 2

    for m in graph:
        if state.get(m) is None:
            visit(m, [m])
    # a package's __init__ may import its own modules (the registration of the built-in methods)
    cycles = [c for c in cycles if not _package_init_cycle(c)]
    assert not cycles, "\n".join(cycles)


def _package_init_cycle(cycle: str) -> bool:
    parts = cycle.split(" -> ")
    return any(p.endswith("__init__") for p in parts) and len({p.split(".")[0] for p in parts}) == 1
