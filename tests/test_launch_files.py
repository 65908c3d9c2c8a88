"""The launch files, read as source (``launch`` is not installed here; a Jazzy install runs them).

Each file declares the arguments its docstring documents, starts executables that setup.py
installs, and includes launch files that exist in the package they name.
"""
from __future__ import annotations

import ast
import re

import pytest

from conftest import ROOT

LAUNCH_FILES = sorted(ROOT.glob('*/launch/*.launch.py'))


def calls(tree, name):
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and getattr(n.func, 'id', getattr(n.func, 'attr', None)) == name]


def keyword(call, name, constants):
    """The value of keyword ``name``: a literal, or a module-level constant's."""
    for kw in call.keywords:
        if kw.arg == name and isinstance(kw.value, ast.Constant):
            return kw.value.value
        if kw.arg == name and isinstance(kw.value, ast.Name):
            return constants[kw.value.id]
    return None


def constants(tree) -> dict:
    return {n.targets[0].id: n.value.value for n in tree.body
            if isinstance(n, ast.Assign) and isinstance(n.value, ast.Constant)}


def declared(tree) -> set[str]:
    return {c.args[0].value for c in calls(tree, 'DeclareLaunchArgument')}


def executables(package: str) -> set[str]:
    setup = (ROOT / package / 'setup.py').read_text()
    return set(re.findall(r"'(\w+) = [\w.]+:\w+'", setup))


def test_every_package_installs_its_launch_files():
    assert {p.parent.parent.name for p in LAUNCH_FILES} == {'ctr_model', 'ctr_rig_driver'}
    for package in ('ctr_model', 'ctr_rig_driver'):
        assert "glob('launch/*.launch.py')" in (ROOT / package / 'setup.py').read_text()


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=[p.name for p in LAUNCH_FILES])
def test_launch_file_starts_installed_executables_and_documents_its_arguments(path):
    tree = ast.parse(path.read_text())
    doc = ast.get_docstring(tree)
    for name in declared(tree):
        assert f'{name}:=' in doc, f'{path.name}: argument {name} is not in the docstring'
    names = constants(tree)
    for node in calls(tree, 'Node'):
        package, executable = keyword(node, 'package', names), keyword(node, 'executable', names)
        if (ROOT / package).is_dir():   # ours; rviz2 installs its own
            assert executable in executables(package), (path.name, package, executable)


def test_experiment_launch_includes_the_model_and_rig_launch_files_with_their_arguments():
    path = ROOT / 'ctr_rig_driver' / 'launch' / 'experiment.launch.py'
    text = path.read_text()
    included = re.findall(r"_include\('(\w+)', '([\w.]+)'", text)
    assert included == [('ctr_model', 'model.launch.py'), ('ctr_rig_driver', 'rig.launch.py')]
    for package, name in included:
        target = ROOT / package / 'launch' / name
        assert target.is_file()
        passed = set(re.findall(r"'(\w+)': ", text.split(f"'{name}'", 1)[1].split(')', 1)[0]))
        assert passed <= declared(ast.parse(target.read_text())), (name, passed)
