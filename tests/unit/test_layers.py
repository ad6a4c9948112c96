"""The packages' layers: each module imports only from its own layer and the layers below it
(the table below, which README.md's layout section shows), and no import cycle exists."""

import ast
import os

import pytest

TOP = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PACKAGE_ROOTS = {
    'project1': os.path.join(TOP, 'src', 'project1', 'src', 'project1'),
    'project1_calibration': os.path.join(TOP, 'src', 'project1_calibration', 'src',
                                         'project1_calibration'),
}

# layer -> the layers it may import (besides itself). A module's layer is its longest
# prefix in this table.
CORE, BAGS, EVALUATION, SIM, OFFLINE = ('project1.core', 'project1.bags',
                                        'project1.evaluation', 'project1.sim',
                                        'project1.offline')
ROS1, ROS2, TOOLS = 'project1.ros1', 'project1.ros2', 'project1.tools'
CALIBRATION = 'project1_calibration'
CALIBRATION_ROS1, CALIBRATION_TOOLS = 'project1_calibration.ros1', 'project1_calibration.tools'
MAY_IMPORT = {
    'project1': (),  # the package itself: nothing
    CORE: (),
    BAGS: (CORE,),
    EVALUATION: (CORE, BAGS),
    SIM: (CORE, BAGS),
    OFFLINE: (CORE, BAGS),
    ROS1: (CORE, BAGS),
    ROS2: (CORE, BAGS),
    TOOLS: (CORE, BAGS, EVALUATION, SIM, OFFLINE),
    CALIBRATION: (CORE, BAGS, EVALUATION, SIM),
    CALIBRATION_ROS1: (CORE, BAGS, EVALUATION, SIM, ROS1, CALIBRATION),
    CALIBRATION_TOOLS: (CORE, BAGS, EVALUATION, SIM, OFFLINE, TOOLS, CALIBRATION),
}


def modules():
    """{module name: path} of every module of both packages."""
    found = {}
    for top, root in PACKAGE_ROOTS.items():
        for folder, _, files in os.walk(root):
            for name in files:
                if not name.endswith('.py'):
                    continue
                parts = os.path.relpath(os.path.join(folder, name), root)[:-3].split(os.sep)
                if parts[-1] == '__init__':
                    parts = parts[:-1]
                found['.'.join([top] + parts)] = os.path.join(folder, name)
    return found


def imports(name, path, known):
    """The project modules that module ``name`` imports, at any depth of its code."""
    package = name if path.endswith('__init__.py') else name.rpartition('.')[0]
    with open(path) as stream:
        tree = ast.parse(stream.read(), path)
    targets = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                up = package.split('.')[:len(package.split('.')) - node.level + 1]
                base = '.'.join(up + ([node.module] if node.module else []))
            for alias in node.names:
                full = base + '.' + alias.name
                targets.add(full if full in known else base)
    return {target for target in targets if target in known and target != name}


def layer_of(name):
    matches = [layer for layer in MAY_IMPORT if name == layer or name.startswith(layer + '.')]
    return max(matches, key=len) if matches else None


def graph():
    known = modules()
    return {name: imports(name, path, known) for name, path in known.items()}


def test_every_module_belongs_to_a_layer():
    assert [name for name in modules() if layer_of(name) is None] == []


def test_imports_point_down_the_layers_only():
    wrong = []
    for name, targets in sorted(graph().items()):
        layer = layer_of(name)
        allowed = (layer,) + MAY_IMPORT[layer]
        wrong += ['%s imports %s' % (name, target) for target in sorted(targets)
                  if layer_of(target) not in allowed]
    assert wrong == []


def cycles(edges):
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycles():
    assert cycles(graph()) == []


@pytest.mark.parametrize('edges, expected', [
    ({'a': {'b'}, 'b': {'a'}}, [['a', 'b']]),
    ({'a': {'b'}, 'b': {'c'}, 'c': {'a'}, 'd': {'a'}}, [['a', 'b', 'c']]),
    ({'a': {'b'}, 'b': set()}, []),
])
def test_the_cycle_check_finds_cycles(edges, expected):
    assert cycles(edges) == expected


def test_the_layer_check_sees_an_import_up_a_layer(tmp_path, monkeypatch):
    package = tmp_path / 'project1'
    (package / 'core').mkdir(parents=True)
    (package / 'core' / 'x.py').write_text('def f():\n    from project1.ros1 import node\n')
    (package / 'ros1').mkdir()
    (package / 'ros1' / 'node.py').write_text('from project1.core import x\n')
    monkeypatch.setitem(PACKAGE_ROOTS, 'project1', str(package))
    monkeypatch.setitem(PACKAGE_ROOTS, 'project1_calibration', str(tmp_path / 'none'))
    edges = graph()
    assert edges['project1.core.x'] == {'project1.ros1.node'}
    assert cycles(edges) == [['project1.core.x', 'project1.ros1.node']]
