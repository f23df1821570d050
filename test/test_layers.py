"""The package's own imports point down the layers, and no module imports itself in a circle.

Layers, lowest first (docs/CONTRIBUTING.md numbers them 0-3 and splits its layer 1 here)::

    0  vehicle_longdyn (the lazy package root), vehicle_longdyn.interfaces, .lazy
    1  vehicle_longdyn.physics
    2  vehicle_longdyn.analysis, .driver, .coastdown
    3  vehicle_longdyn.io
    4  vehicle_longdyn.nodes, .cli, .demo, .api (the entry points)

A module may import from its own layer or any lower one, never from a higher one. Every import
counts, also one inside a function (a lazy import is still a dependency). Cycles are refused
between modules and between the sub-packages of one layer. A module the table does not name
is an entry point (layer 4): nothing below may import it until it is given a layer here.
"""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = 'vehicle_longdyn'
LAYERS = {
    PACKAGE: 0, f'{PACKAGE}.interfaces': 0,
    f'{PACKAGE}.lazy': 0, f'{PACKAGE}.physics': 1,
    f'{PACKAGE}.analysis': 2, f'{PACKAGE}.driver': 2, f'{PACKAGE}.coastdown': 2,
    f'{PACKAGE}.io': 3,
    f'{PACKAGE}.nodes': 4, f'{PACKAGE}.cli': 4, f'{PACKAGE}.demo': 4, f'{PACKAGE}.api': 4,
    f'{PACKAGE}.sweeps': 4,
}
TOP = max(LAYERS.values())


def module_name(path: pathlib.Path, root: pathlib.Path) -> str:
    parts = list(path.relative_to(root).with_suffix('').parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


def modules(root: pathlib.Path):
    """Dotted name -> (path, is_package) of every module of the package under ``root``."""
    found = {}
    for path in sorted((root / PACKAGE).rglob('*.py')):
        found[module_name(path, root)] = (path, path.name == '__init__.py')
    return found


def layer_of(name: str) -> int:
    """The layer of a module: that of the longest entry of LAYERS it belongs to."""
    best = None
    for prefix in LAYERS:
        if name == prefix or name.startswith(prefix + '.'):
            if best is None or len(prefix) > len(best):
                best = prefix
    if best == PACKAGE and name != PACKAGE:
        return TOP   # a module the table does not name yet: an entry point
    return LAYERS[best]


def unit_of(name: str) -> str:
    """The sub-package (or top-level module) a module belongs to, e.g. vehicle_longdyn.io."""
    return '.'.join(name.split('.')[:2])


def imports(name: str, path: pathlib.Path, is_package: bool, known) -> list:
    """``(line, imported module)`` of every import of a package module by ``name``."""
    tree = ast.parse(path.read_text(encoding='utf-8'), str(path))
    base = name if is_package else name.rpartition('.')[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                anchor = base
                for _ in range(node.level - 1):
                    anchor = anchor.rpartition('.')[0]
                module = f'{anchor}.{node.module}' if node.module else anchor
            else:
                module = node.module or ''
            # ``from pkg import mod`` depends on pkg.mod when that is a module
            targets = [f'{module}.{alias.name}' if f'{module}.{alias.name}' in known
                       else module for alias in node.names]
        else:
            continue
        for target in targets:
            if target == PACKAGE or target.startswith(PACKAGE + '.'):
                while target not in known and '.' in target:
                    target = target.rpartition('.')[0]   # an attribute of a module
                found.append((node.lineno, target))
    return found


def import_graph(root: pathlib.Path):
    known = modules(root)
    return {name: imports(name, path, is_package, known)
            for name, (path, is_package) in known.items()}, known


def upward_imports(root: pathlib.Path):
    graph, known = import_graph(root)
    bad = []
    for name, edges in graph.items():
        for line, target in edges:
            if layer_of(target) > layer_of(name):
                path = known[name][0].relative_to(root)
                bad.append(f'{path}:{line}: {name} (layer {layer_of(name)}) imports {target} '
                           f'(layer {layer_of(target)})')
    return bad


def find_cycle(graph):
    """One cycle of a ``{node: {successors}}`` graph as a list of nodes, or None."""
    state = {}

    def visit(node, stack):
        state[node] = 'open'
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 'open':
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                cycle = visit(nxt, stack)
                if cycle:
                    return cycle
        stack.pop()
        state[node] = 'done'
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node, [])
            if cycle:
                return cycle
    return None


def cycles(root: pathlib.Path):
    """A module cycle and a cycle between sub-packages, each None when there is none.

    A package's ``__init__`` re-exporting its own modules is not a cycle of the package with
    itself, so edges from a package to its own modules are left out.
    """
    graph, _ = import_graph(root)
    by_module = {name: {t for _, t in edges if t != name and not t.startswith(name + '.')}
                 for name, edges in graph.items()}
    by_unit = {}
    for name, edges in graph.items():
        for _, target in edges:
            if unit_of(target) != unit_of(name) and unit_of(target) != PACKAGE:
                by_unit.setdefault(unit_of(name), set()).add(unit_of(target))
    return find_cycle(by_module), find_cycle(by_unit)


def test_no_module_imports_from_a_higher_layer():
    bad = upward_imports(ROOT)
    assert not bad, '\n'.join(bad)


def test_no_import_cycles():
    module_cycle, unit_cycle = cycles(ROOT)
    assert module_cycle is None, ' -> '.join(module_cycle)
    assert unit_cycle is None, ' -> '.join(unit_cycle)


def write(root, rel, text=''):
    path = root / PACKAGE / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def test_the_guard_finds_upward_and_lazy_imports(tmp_path):
    write(tmp_path, '__init__.py')
    write(tmp_path, 'interfaces.py')
    write(tmp_path, 'physics/__init__.py', 'from vehicle_longdyn.physics.model import run\n')
    write(tmp_path, 'physics/model.py', 'from vehicle_longdyn import interfaces\n'
                                        'def run():\n'
                                        '    from vehicle_longdyn.io.bags import read\n')
    write(tmp_path, 'io/__init__.py')
    write(tmp_path, 'io/bags.py', 'from . import csvio\nfrom ..physics import model\n')
    write(tmp_path, 'io/csvio.py', 'from .. import interfaces\n')
    write(tmp_path, 'sweep.py', 'from vehicle_longdyn.cli import main\n')
    write(tmp_path, 'coastdown/fit.py', 'from vehicle_longdyn.sweep import run\n')
    assert upward_imports(tmp_path) == [
        'vehicle_longdyn/coastdown/fit.py:1: vehicle_longdyn.coastdown.fit (layer 2) imports '
        'vehicle_longdyn.sweep (layer 4)',
        'vehicle_longdyn/physics/model.py:3: vehicle_longdyn.physics.model (layer 1) imports '
        'vehicle_longdyn.io.bags (layer 3)',
    ]


def test_the_guard_finds_module_and_sub_package_cycles(tmp_path):
    write(tmp_path, '__init__.py')
    write(tmp_path, 'io/__init__.py', 'from vehicle_longdyn.io.bags import read\n')
    write(tmp_path, 'io/bags.py', 'from . import csvio\n')
    write(tmp_path, 'io/csvio.py', 'import vehicle_longdyn.io.bags\n')
    assert cycles(tmp_path) == (['vehicle_longdyn.io.bags', 'vehicle_longdyn.io.csvio',
                                 'vehicle_longdyn.io.bags'], None)
    write(tmp_path, 'io/csvio.py', '')
    assert cycles(tmp_path) == (None, None)
    write(tmp_path, 'analysis/a.py', 'from vehicle_longdyn.driver.b import x\n')
    write(tmp_path, 'driver/b.py', '')
    write(tmp_path, 'driver/c.py', 'from vehicle_longdyn.analysis.d import y\n')
    write(tmp_path, 'analysis/d.py', '')
    assert cycles(tmp_path) == (None, ['vehicle_longdyn.analysis', 'vehicle_longdyn.driver',
                                       'vehicle_longdyn.analysis'])


@pytest.mark.parametrize('name, layer', [
    ('vehicle_longdyn', 0), ('vehicle_longdyn.interfaces', 0),
    ('vehicle_longdyn.physics.kernel', 1), ('vehicle_longdyn.coastdown.fit', 2),
    ('vehicle_longdyn.io.bags', 3), ('vehicle_longdyn.cli.replay', 4),
    ('vehicle_longdyn.something_new', 4),
])
def test_layer_of(name, layer):
    assert layer_of(name) == layer
