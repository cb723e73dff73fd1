"""The package's layout, read from its source (no imports run): modules outside core use
only core's public names, imports run one way (panels, operators, the CLI and its commands
-> services -> shaders -> core; properties -> services), there are no import circles,
nothing is imported inside a function but Blender's own modules and two slow libraries, no
function is longer than a screen without saying why, and ARCHITECTURE.md's groups of
services are the files there, in an order their imports follow."""
import ast
import os

import pytest
from helpers.paths import ROOT

PACKAGE = os.path.join(ROOT, "volumina")
# a layer may import the layers below it (and itself)
RANKS = {"core": 0, "shaders": 1, "services": 2, "properties": 3, "operators": 3, "cli": 3, "commands": 3,
         "panels": 4, "blender_glue": 5, "__init__": 5}
LAZY_OK = ("bpy", "gpu", "gpu_extras", "openvdb",      # Blender's modules, importable only inside it
           "colour", "zarr")   # slow to import (0.33 s, 0.2 s by -X importtime), which every start would pay


PATHS = {}    # module -> its file


def modules():
    out = {}
    for folder, _, files in os.walk(PACKAGE):
        if "wheels" in folder.split(os.sep):
            continue
        for f in files:
            if f.endswith(".py"):
                path = os.path.join(folder, f)
                rel = os.path.relpath(path, PACKAGE)[:-3].replace(os.sep, ".")
                name = rel[:-len(".__init__")] if rel.endswith(".__init__") else rel
                with open(path, encoding="utf-8") as fh:
                    out[name] = ast.parse(fh.read(), path)
                PATHS[name] = path
    return out


def resolve(module: str, node: ast.ImportFrom) -> str | None:
    """The package-relative module an ImportFrom names, None outside the package."""
    if node.level == 0:
        return node.module[len("volumina."):] if node.module and node.module.startswith("volumina.") else None
    package = module.split(".")
    is_package = os.path.isdir(os.path.join(PACKAGE, *package))
    base = package if is_package else package[:-1]
    base = base[:len(base) - (node.level - 1)] if node.level > 1 else base
    return ".".join([*base, *([node.module] if node.module else [])])


def internal_imports(mods):
    """{module: [(imported module, names, top-level?)]} within the package."""
    out = {}
    for name, tree in mods.items():
        found = []
        top = set(map(id, tree.body))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                target = resolve(name, node)
                if target is not None:
                    names = [a.name for a in node.names]
                    # "from . import x" imports modules
                    for n in names:
                        if f"{target}.{n}".lstrip(".") in mods:
                            found.append((f"{target}.{n}".lstrip("."), [], id(node) in top))
                            names = [m for m in names if m != n]
                    found.append((target.lstrip(".") or "__init__", names, id(node) in top))
        out[name] = found
    return out


MODS = modules()
IMPORTS = internal_imports(MODS)


def layer(module: str) -> str:
    return module.split(".")[0]


def test_nothing_outside_core_uses_a_private_core_name():
    bad = []
    for module, found in IMPORTS.items():
        if layer(module) == "core":
            continue
        for target, names, _ in found:
            if layer(target) == "core":
                bad += [f"{module}: from {target} import {n}" for n in names if n.startswith("_")]
        core_aliases = {a.asname or a.name for n in ast.walk(MODS[module]) if isinstance(n, ast.ImportFrom)
                        and (resolve(module, n) or "").startswith("core") for a in n.names}
        for node in ast.walk(MODS[module]):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in core_aliases and node.attr.startswith("_")):
                bad.append(f"{module}: {node.value.id}.{node.attr}")
    assert not bad, bad


def test_imports_run_one_way():
    bad = []
    for module, found in IMPORTS.items():
        for target, _, _ in found:
            if RANKS[layer(target)] > RANKS[layer(module)] or (
                    layer(module) == "operators" and layer(target) == "properties"):
                bad.append(f"{module} -> {target}")
    assert not bad, bad


def test_no_import_circles():
    graph = {m: {t for t, _, top in found if top and t in MODS and t != m} for m, found in IMPORTS.items()}
    seen, stack, cycles = set(), [], []

    def visit(m):
        if m in stack:
            cycles.append(stack[stack.index(m):] + [m])
            return
        if m in seen:
            return
        seen.add(m)
        stack.append(m)
        for t in sorted(graph.get(m, ())):
            visit(t)
        stack.pop()
    for m in sorted(graph):
        visit(m)
    assert not cycles, cycles


def test_only_blender_modules_are_imported_inside_functions():
    """(The package's __init__ imports its Blender glue inside register(), so that importing
    volumina.core never imports Blender: that is the one exception.)"""
    bad = []
    for module, tree in MODS.items():
        if module == "__init__":
            continue
        for fn in ast.walk(tree):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(fn):
                if isinstance(node, ast.Import):
                    bad += [f"{module}.{fn.name}: import {a.name}" for a in node.names
                            if a.name.split(".")[0] not in LAZY_OK]
                elif isinstance(node, ast.ImportFrom):
                    root = (node.module or "").split(".")[0]
                    if node.level or root not in LAZY_OK:
                        bad.append(f"{module}.{fn.name}: from {'.' * node.level}{node.module or ''} import ...")
    assert not bad, bad


@pytest.mark.parametrize("module", sorted(m for m in MODS if layer(m) == "core"))
def test_core_never_imports_blender(module):
    for node in ast.walk(MODS[module]):
        names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                 else [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else [])
        assert not any(n.split(".")[0] in ("bpy", "gpu", "mathutils", "gpu_extras") for n in names), module


MAX_FUNCTION_LINES = 80


def test_no_function_is_longer_than_a_screen():
    """A function over MAX_FUNCTION_LINES lines carries a comment saying why it is one
    piece ('# one piece: ...')."""
    bad = []
    for module, tree in MODS.items():
        with open(PATHS[module], encoding="utf-8") as f:
            lines = f.read().splitlines()
        for fn in ast.walk(tree):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                body = lines[fn.lineno - 1:fn.end_lineno]
                if len(body) > MAX_FUNCTION_LINES and not any("# one piece:" in line for line in body):
                    bad.append(f"{module}.{fn.name}: {len(body)} lines")
    assert not bad, bad


def test_the_services_groups_in_architecture_md_are_the_files_and_their_order():
    """ARCHITECTURE.md lists services/ by what they serve, in reading order: each file is
    listed once, and imports only from its own group or one listed before it."""
    import re
    with open(os.path.join(ROOT, "ARCHITECTURE.md"), encoding="utf-8") as f:
        text = f.read()
    start = text.index("\n  services/ ")
    block = text[start:text.index("\n  operators/ ", start)]
    groups, current = [], None
    for line in block.splitlines()[3:]:
        head = re.match(r"\s{23}([a-z ]+): (.*)", line)
        if head:
            current = (head.group(1), [])
            groups.append(current)
            line = head.group(2)
        current[1].extend(re.findall(r"(\w+)\.py", line))
    rank = {f"services.{f}": i for i, (_, files) in enumerate(groups) for f in files}
    listed = [f for _, files in groups for f in files]
    actual = sorted(m for m in MODS if layer(m) == "services" and m != "services")
    assert sorted(f"services.{f}" for f in listed) == actual and len(listed) == len(set(listed))
    bad = [f"{m} -> {t}" for m in actual for t, _, _ in IMPORTS[m] if t in rank and rank[t] > rank[m]]
    assert not bad, bad
