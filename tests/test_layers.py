"""The house's floors: imports run one way, with no circles, and the ROS-free rooms stay so.

Read from the sources (the ast of every module), not by importing them.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

from conftest import ROOT

PACKAGES = ('ctr_msgs_py', 'ctr_model', 'ctr_rig_driver')


def modules() -> dict[str, Path]:
    out = {}
    for package in PACKAGES:
        base = ROOT / package
        for path in (base / package).rglob('*.py'):
            parts = path.relative_to(base).with_suffix('').parts
            name = '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)
            out[name] = path
    return out


MODULES = modules()


def imports_of(name: str) -> set[str]:
    """The project modules ``name`` imports (absolute and relative, at any depth)."""
    path = MODULES[name]
    package = name if path.name == '__init__.py' else name.rpartition('.')[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                anchor = package.split('.')
                anchor = anchor[:len(anchor) - node.level + 1]
                base = '.'.join(anchor + ([base] if base else []))
            targets = [f'{base}.{a.name}' for a in node.names] + [base]
        for target in targets:
            while target and target not in MODULES:
                target = target.rpartition('.')[0]
            if target and target != name:
                found.add(target)
    return found


GRAPH = {name: imports_of(name) for name in MODULES}


def reaches(start: str, goal: str) -> bool:
    seen, todo = set(), [start]
    while todo:
        here = todo.pop()
        for nxt in GRAPH[here]:
            if nxt == goal:
                return True
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return False


def test_every_module_is_seen():
    assert {'ctr_msgs_py.contract', 'ctr_model.mechanics.two_tube.torsion', 'ctr_rig_driver.sim.plant',
            'ctr_rig_driver.experiment.run', 'ctr_rig_driver.analysis.steps'} <= set(MODULES)


def test_no_import_circle():
    circles = sorted(f'{a} <-> {b}' for a in GRAPH for b in GRAPH[a]
                     if a < b and reaches(b, a) and not b.startswith(a + '.')
                     and not a.startswith(b + '.'))
    assert not circles, circles


@pytest.mark.parametrize('lower, higher', [
    ('ctr_msgs_py', 'ctr_model'), ('ctr_msgs_py', 'ctr_rig_driver'), ('ctr_model', 'ctr_rig_driver'),
    ('ctr_model.mechanics', 'ctr_model.'),
    ('ctr_rig_driver.sim', 'ctr_rig_driver.nodes'), ('ctr_rig_driver.sim', 'ctr_rig_driver.experiment'),
    ('ctr_rig_driver.control', 'ctr_rig_driver.nodes'),
    ('ctr_rig_driver.analysis', 'ctr_rig_driver.experiment'),
    ('ctr_rig_driver.bag', 'ctr_rig_driver.analysis'),
])
def test_imports_run_one_way(lower, higher):
    wrong = sorted(f'{a} imports {b}' for a in GRAPH if a.startswith(lower)
                   for b in GRAPH[a] if b.startswith(higher) and not b.startswith(lower))
    assert not wrong, wrong


# The packages with a public API: code outside each imports only the names its __init__
# exports, never one of its submodules (the tests may reach inside).
PUBLIC_ROOMS = ('ctr_model.mechanics', 'ctr_model.reading')
SCRIPTS = sorted((ROOT / 'benchmarks').glob('*.py')) + sorted((ROOT / 'studies').glob('*.py'))


def absolute_imports(path: Path) -> set[str]:
    """The modules a script names in its absolute imports (``import a.b``, ``from a.b import c``
    as a.b and a.b.c)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            found |= {node.module} | {f'{node.module}.{a.name}' for a in node.names}
    return found


def reaches_inside(room: str, target: str) -> bool:
    return target.startswith(room + '.') and target in MODULES


@pytest.mark.parametrize('room', PUBLIC_ROOMS)
def test_code_outside_a_public_room_imports_only_its_public_names(room):
    wrong = sorted(f'{a} imports {b}' for a in GRAPH if not (a == room or a.startswith(room + '.'))
                   for b in GRAPH[a] if reaches_inside(room, b))
    wrong += sorted(f'{path.relative_to(ROOT)} imports {b}' for path in SCRIPTS
                    for b in absolute_imports(path) if reaches_inside(room, b))
    assert not wrong, wrong


def test_the_room_check_sees_a_submodule_import(tmp_path):
    """The check above fails on the imports it is there to catch."""
    script = tmp_path / 'bench.py'
    script.write_text('from ctr_model.mechanics.two_tube.centerline import centerline\n'
                      'import ctr_model.reading.fit\nfrom ctr_model.mechanics import solve\n')
    inside = {b for b in absolute_imports(script) for room in PUBLIC_ROOMS if reaches_inside(room, b)}
    assert inside == {'ctr_model.mechanics.two_tube.centerline', 'ctr_model.reading.fit'}


def ros_imports(name: str) -> set[str]:
    tree = ast.parse(MODULES[name].read_text())
    names = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    names |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    return {n for n in names if n.split('.')[0] in ('rclpy', 'launch', 'launch_ros')}


@pytest.mark.parametrize('room', ['ctr_model.mechanics', 'ctr_model.reading', 'ctr_model.params',
                                  'ctr_model.tube_geometry', 'ctr_rig_driver.sim',
                                  'ctr_rig_driver.control', 'ctr_rig_driver.rig',
                                  'ctr_msgs_py.parameters', 'ctr_msgs_py.param_file',
                                  'ctr_msgs_py.convert'])
def test_the_ros_free_rooms_import_no_ros(room):
    inside = [n for n in MODULES if n == room or n.startswith(room + '.')]
    assert inside
    reached = set()
    todo = list(inside)
    while todo:
        here = todo.pop()
        if here in reached:
            continue
        reached.add(here)
        todo += [m for m in GRAPH[here] if m != 'ctr_msgs_py']   # its __init__ loads lazily
    offenders = {n: ros_imports(n) for n in reached if ros_imports(n)}
    assert not offenders, offenders
