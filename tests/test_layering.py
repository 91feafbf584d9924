"""The layers point one way (issue 8): the generator never imports the host tools, the
CLI sits on top, and no module of the generator imports another in a circle."""
import ast
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def module_name(path: pathlib.Path) -> str:
    return ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")


def imports_of(path: pathlib.Path, package: str, modules: set | None = None, top_level_only=False) -> set[str]:
    """Modules of `package` that a file imports (absolute and relative).  `from P import m`
    counts as P.m when that is a module (in `modules`), else as P."""
    tree = ast.parse(path.read_text())
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    here = module_name(path)
    is_pkg = path.name == "__init__.py"
    out = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here if is_pkg and node.level == 1 else here.rsplit(".", node.level - is_pkg)[0]
                mod = f"{base}.{node.module}" if node.module else base
            else:
                mod = node.module or ""
            subs = {f"{mod}.{a.name}" for a in node.names}
            known = {m for m in subs if modules is not None and m in modules}
            out |= known if known == subs else known | {mod}
    return {m for m in out if m == package or m.startswith(package + ".")}


def test_no_mention_of_host_tools_in_the_generator():
    hits = [str(p) for p in (ROOT / "lnoc_codegen").rglob("*") if p.is_file() and p.suffix in (".py", ".j2")
            and "host_tools" in p.read_text()]
    assert hits == []


def test_importing_the_generator_does_not_import_the_host_tools(tmp_path):
    code = ("import sys, lnoc_codegen.compose, lnoc_codegen.api, lnoc_codegen.examples;"
            "from lnoc_codegen.examples import NAMES, load;"
            f"[lnoc_codegen.api.generate(load(n), {str(tmp_path)!r} + '/' + n) for n in ('dc_motor', 'vessel')];"
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'host_tools'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_nothing_imports_the_cli():
    for p in ROOT.rglob("*.py"):
        rel = p.relative_to(ROOT)
        if rel.parts[0] in (".venv", "build", "tests") or rel.parts[:2] == ("host_tools", "cli"):
            continue
        assert not imports_of(p, "host_tools.cli"), rel


def test_no_import_cycle_among_the_generators_modules():
    """Module-level imports only (imports inside functions run later and cannot cycle at import)."""
    files = {module_name(p): p for p in (ROOT / "lnoc_codegen").rglob("*.py")}
    modules = set(files)
    graph = {m: {d for d in imports_of(p, "lnoc_codegen", modules, top_level_only=True) if d in modules} - {m}
             for m, p in files.items()}
    seen, stack, cycles = set(), [], []

    def visit(m):
        if m in stack:
            cycles.append(stack[stack.index(m):] + [m])
            return
        if m in seen:
            return
        seen.add(m)
        stack.append(m)
        for d in sorted(graph[m]):
            visit(d)
        stack.pop()

    for m in sorted(graph):
        visit(m)
    assert cycles == []
