"""The package layout holds: what each layer loads, and which names cross module boundaries.

- Importing the core (roloma_planner without its system tools ros/, cli/, system/) in a fresh interpreter
  loads no rclpy, no mujoco and nothing of roloma_sim or roloma_msgs; roloma_sim.control loads neither
  mujoco nor rclpy; roloma_sim loads no rclpy.
- Statically (ast, lazy imports inside functions included), over every product package: no module
  imports a private name (a leading underscore, not a dunder) of another module, neither with
  `from x import _y` / `import x._y` nor as an attribute `x._y` of an imported project module (the
  attribute rule is for the project's modules only: the standard library has public names such as
  os._exit); and the core imports nothing of the system tools, roloma_sim, roloma_msgs, rclpy or mujoco.
"""
from __future__ import annotations

import ast
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from test.conftest import REPO_ROOT

PRODUCT_PACKAGES = ("roloma_planner", "roloma_sim", "roloma_msgs_py", "bench")
SYSTEM_TOOLS = ("roloma_planner.ros", "roloma_planner.cli", "roloma_planner.system")
CORE_MUST_NOT_IMPORT = (*SYSTEM_TOOLS, "roloma_sim", "roloma_msgs", "roloma_msgs_py", "rclpy", "mujoco")


def _modules(package: str, root: Path = REPO_ROOT) -> dict[str, Path]:
    """Every module of `package` (dotted) in this checkout: dotted name -> file."""
    out = {}
    for path in sorted((root / Path(*package.split("."))).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _within(name: str, prefixes) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def _core_modules() -> list[str]:
    return [m for m in _modules("roloma_planner") if not _within(m, SYSTEM_TOOLS)]


# ---- what importing a layer loads ----------------------------------------------------------------------
_PROBE = textwrap.dedent("""
    import importlib, json, sys
    forbidden = set(sys.argv[1].split(","))
    def loaded():
        return {m for m in sys.modules if m.split(".")[0] in forbidden}
    out = {}
    for name in sys.argv[2:]:
        before = loaded()
        importlib.import_module(name)
        new = loaded() - before
        if new:
            out[name] = sorted({m.split(".")[0] for m in new})
    print(json.dumps(out))
""")

LAYERS = {
    "core": (_core_modules, ("rclpy", "mujoco", "roloma_sim", "roloma_msgs", "roloma_msgs_py")),
    "roloma_sim.control": (lambda: list(_modules("roloma_sim.control")), ("mujoco", "rclpy")),
    "roloma_sim": (lambda: list(_modules("roloma_sim")), ("rclpy",)),
}


@pytest.mark.parametrize("layer", LAYERS)
def test_importing_a_layer_loads_no_forbidden_package(layer):
    """Each module of the layer imported in turn in a fresh interpreter (from this checkout); a failure
    names the module whose import first loaded a forbidden package."""
    modules, forbidden = LAYERS[layer]
    names = modules()
    assert len(names) > 1, names
    p = subprocess.run([sys.executable, "-c", _PROBE, ",".join(forbidden), *names], cwd=REPO_ROOT,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    culprits = json.loads(p.stdout.strip().splitlines()[-1])
    assert not culprits, f"importing the {layer} loads what it must not: " + "; ".join(
        f"{m} loads {', '.join(pk)}" for m, pk in culprits.items())


# ---- what the modules import (static) -------------------------------------------------------------------
def _private(name: str) -> bool:
    return name.startswith("_") and not name.endswith("__")


def _imported_from(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    """The absolute module a `from ... import` reads from (relative imports resolved)."""
    if not node.level:
        return node.module
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[:len(base) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def _is_project_module(name: str) -> bool:
    """A module (or package) of the product packages in this checkout."""
    if name.split(".")[0] not in PRODUCT_PACKAGES:
        return False
    path = REPO_ROOT / Path(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def _imports(tree: ast.AST, module: str, is_package: bool):
    """(node, module imported or imported from, name or None, local name) for every import statement."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node, alias.name, None, alias.asname or alias.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom):
            src = _imported_from(node, module, is_package)
            for alias in node.names:
                yield node, src, alias.name, alias.asname or alias.name


def private_imports(source: str, module: str, is_package: bool = False) -> list[str]:
    """The private names that `module` (whose text is `source`) takes from other modules, one line each."""
    tree = ast.parse(source)
    found = []                                         # (line, column, what)
    bound = {}                                         # local name -> the project module it is bound to
    for node, src, name, local in _imports(tree, module, is_package):
        if name is None:
            if any(_private(part) for part in src.split(".")):
                found.append((node.lineno, node.col_offset, f"imports {src}"))
            elif _is_project_module(src):
                bound[local] = src if local != src.split(".")[0] else local
        elif _private(name):
            found.append((node.lineno, node.col_offset, f"imports {name} from {src}"))
        elif _is_project_module(f"{src}.{name}"):
            bound[local] = f"{src}.{name}"
    for node in ast.walk(tree):
        if not isinstance(node, ast.Attribute):
            continue
        chain, base = [], node
        while isinstance(base, ast.Attribute):
            chain.insert(0, base.attr)
            base = base.value
        if not (isinstance(base, ast.Name) and base.id in bound):
            continue
        target = bound[base.id]
        for attr in chain:                             # down the chain of modules to the first private name
            if _private(attr):
                what = (node.lineno, node.col_offset, f"uses {attr} of {target}")
                if target != module and what not in found:
                    found.append(what)
                break
            target = f"{target}.{attr}"
            if not _is_project_module(target):
                break
    return [f"{module}:{line} {what}" for line, _, what in sorted(found)]


@pytest.mark.parametrize("package", PRODUCT_PACKAGES)
def test_no_module_imports_a_private_name_of_another(package):
    found = []
    for module, path in _modules(package).items():
        found += private_imports(path.read_text(), module, path.name == "__init__.py")
    assert not found, "private names used across modules:\n  " + "\n  ".join(found)


def test_the_private_name_check_sees_every_form():
    source = textwrap.dedent("""
        from __future__ import annotations
        import os
        import roloma_planner.trajectory
        import roloma_planner.ros.client as client
        from roloma_planner.trajectory import _json_default, Trajectory
        from .recorder import _msg_class
        from roloma_planner.ros import bag

        def f(self):
            os._exit(0)                                   # the standard library's public name: allowed
            self._x, bag.__name__, Trajectory._private    # not an attribute of a module: allowed
            roloma_planner.trajectory._json_default(1)
            return client._init, bag._read
    """)
    found = private_imports(source, "roloma_planner.ros.nodes.replayer")
    assert [f.split(" ", 1)[1] for f in found] == [
        "imports _json_default from roloma_planner.trajectory",
        "imports _msg_class from roloma_planner.ros.nodes.recorder",
        "uses _json_default of roloma_planner.trajectory",
        "uses _init of roloma_planner.ros.client",
        "uses _read of roloma_planner.ros.bag",
    ], found


def test_the_core_imports_no_system_tool_nor_the_simulator():
    found = []
    for module, path in _modules("roloma_planner").items():
        if _within(module, SYSTEM_TOOLS):
            continue
        for node, src, name, _ in _imports(ast.parse(path.read_text()), module, path.name == "__init__.py"):
            target = src if name is None or _within(src, CORE_MUST_NOT_IMPORT) else f"{src}.{name}"
            if _within(target, CORE_MUST_NOT_IMPORT):
                found.append(f"{module}:{node.lineno} imports {target}")
    assert not found, "the core imports what it must not:\n  " + "\n  ".join(found)


def test_no_undefined_or_unused_names():
    """pyflakes over the product and the tests: an undefined name (e.g. a helper moved without its
    import) or an unused import fails here, before any process trips over it."""
    import io

    from pyflakes import api, reporter

    out, err = io.StringIO(), io.StringIO()
    n = sum(api.checkRecursive([str(REPO_ROOT / p)], reporter.Reporter(out, err))
            for p in ("roloma_planner", "roloma_sim", "roloma_msgs_py", "bench", "test"))
    assert n == 0, out.getvalue() + err.getvalue()
