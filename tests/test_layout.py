"""The package's architecture, checked: subpackages in layers that follow the pipeline, none
importing a layer above it, and no import cycles between modules (docs/conventions.md, "Layout").

Every import counts, those inside functions too: a lazy import that closes a cycle still ties
the two modules together. A name another module uses is public, imported (``from x import
_name``) or reached as an attribute (``obj._name``) alike."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "hullmocap"

#: the layers, lowest first: a subpackage imports from its own layer's subpackage and from the
#: layers below it only
LAYERS = [
    {"validate", "fileio"},
    {"camera"},
    {"hull", "silhouette"},
    {"skeleton"},
    {"fit", "tracking"},
    {"capture", "synth"},
    {"calibrate", "export"},
    {"pipeline"},
    {"evaluation"},
    {"viz"},
    {"cli"},
]
LEVEL = {name: i for i, layer in enumerate(LAYERS) for name in layer}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _imports(modules: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> the hullmocap modules it imports (a package's name where a name of the package
    itself is imported)."""
    out: dict[str, set[str]] = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        found = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                found |= {a.name for a in node.names if a.name.split(".")[0] == "hullmocap"}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                if target.split(".")[0] != "hullmocap":
                    continue
                for a in node.names:
                    sub = f"{target}.{a.name}"
                    found.add(sub if sub in modules else target)
        out[name] = {m for m in found if m in modules and m != name}
    return out


def _subpackage(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def test_every_subpackage_has_a_layer():
    names = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").is_file()}
    names |= {p.stem for p in PACKAGE.glob("*.py") if p.stem != "__init__"}
    assert names == set(LEVEL), f"not in LAYERS: {names - set(LEVEL)}; gone: {set(LEVEL) - names}"


def test_every_subpackage_init_names_its_modules_and_has_all():
    """A subpackage's ``__init__`` lists its modules in its docstring (as ``name``) and says
    what it exports (``__all__``); the top-level package has an ``__all__`` too."""
    bad = []
    for init in sorted(PACKAGE.glob("*/__init__.py")):
        tree = ast.parse(init.read_text(encoding="utf-8"))
        doc = ast.get_docstring(tree) or ""
        for module in sorted(init.parent.glob("*.py")):
            if module.name != "__init__.py" and f"``{module.stem}``" not in doc \
                    and f"{init.parent.name}.{module.stem}`" not in doc:
                bad.append(f"{init.parent.name}/__init__.py names no module {module.stem}")
    for init in [PACKAGE / "__init__.py", *sorted(PACKAGE.glob("*/__init__.py"))]:
        tree = ast.parse(init.read_text(encoding="utf-8"))
        if not any(isinstance(n, ast.Assign) and any(getattr(t, "id", None) == "__all__" for t in n.targets)
                   for n in tree.body):
            bad.append(f"{init.relative_to(PACKAGE)} has no __all__")
    assert not bad, "\n".join(bad)


def test_no_subpackage_imports_a_layer_above_or_beside_it():
    bad = []
    for module, targets in _imports(_modules()).items():
        here = _subpackage(module)
        for target in targets:
            there = _subpackage(target)
            if here is None or there is None or here == there:
                continue
            if LEVEL[there] >= LEVEL[here]:
                bad.append(f"{module} imports {target} ({there} is not below {here})")
    assert not bad, "\n".join(sorted(bad))


def test_no_module_imports_another_modules_private_names():
    """A name another module needs is public where it is defined (tests may reach further)."""
    modules = _modules()
    bad = []
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ImportFrom):
                continue
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "hullmocap" or target == name:
                continue
            for a in node.names:
                if a.name.startswith("_") and not a.name.startswith("__"):
                    bad.append(f"{name} imports {a.name} from {target}")
    assert not bad, "\n".join(sorted(bad))


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _private_attribute_uses(source: str) -> list[tuple[int, str]]:
    """(line, expression) of each ``<expr>._name`` in ``source`` that reaches into another
    module's private member: ``<expr>`` is not ``self``, ``cls`` or ``super()``, and ``_name``
    is defined nowhere in the module (not a function, class or variable of it, nor assigned as
    ``self._name`` or ``cls._name`` in it)."""
    tree = ast.parse(source)
    defined = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            defined.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            defined.add(node.id)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store) \
                and isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"):
            defined.add(node.attr)
    out = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Attribute) or not _private(node.attr) or node.attr in defined:
            continue
        v = node.value
        if isinstance(v, ast.Name) and v.id in ("self", "cls"):
            continue
        if isinstance(v, ast.Call) and isinstance(v.func, ast.Name) and v.func.id == "super":
            continue
        out.append((node.lineno, ast.unparse(node)))
    return sorted(out)


#: private members used across modules until their owners make them public: (module, expression)
#: -> why
PRIVATE_ATTRIBUTE_ALLOWED: dict[tuple[str, str], str] = {}


def test_no_module_uses_another_modules_private_attributes():
    """``obj._name`` only where ``_name`` is the module's own (tests may reach further)."""
    found = set()
    for name, path in _modules().items():
        for line, expr in _private_attribute_uses(path.read_text(encoding="utf-8")):
            found.add((name, expr, line))
    bad = [f"{name}:{line}: {expr}" for name, expr, line in sorted(found)
           if (name, expr) not in PRIVATE_ATTRIBUTE_ALLOWED]
    assert not bad, "\n".join(bad)
    stale = set(PRIVATE_ATTRIBUTE_ALLOWED) - {(name, expr) for name, expr, _ in found}
    assert not stale, f"allowed but no longer used (remove from PRIVATE_ATTRIBUTE_ALLOWED): {stale}"


@pytest.mark.parametrize("source, expected", [
    ("def f(x):\n    return x._hidden\n", [(2, "x._hidden")]),
    ("import m\nm._helper()\nm.obj._state = 1\n", [(2, "m._helper"), (3, "m.obj._state")]),
    ("class A:\n    def __init__(self):\n        self._n = 0\n\n"
     "    def same(self, other):\n        return other._n + self._n + super()._m\n", []),
    ("def _f():\n    pass\n\nclass B:\n    _k = 1\n\ng = B()._k, _f, B._k, x.__dict__\n", []),
])
def test_the_private_attribute_finder(source, expected):
    assert _private_attribute_uses(source) == expected


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out = []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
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


def test_no_import_cycles_between_modules():
    graph = _imports(_modules())
    # a package's __init__ re-exports its modules: an edge module -> its own package's
    # __init__ is the package importing itself, not a cycle between two modules
    for module, targets in graph.items():
        graph[module] = {t for t in targets if not module.startswith(t + ".")}
    assert _cycles(graph) == []


@pytest.mark.parametrize("graph, expected", [
    ({"a": {"b"}, "b": {"a"}, "c": {"a"}}, [["a", "b"]]),
    ({"a": {"b"}, "b": {"c"}, "c": set()}, []),
])
def test_the_cycle_finder(graph, expected):
    assert _cycles(graph) == expected
