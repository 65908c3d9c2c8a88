"""Security: nothing read from a message or a file is evaluated; YAML is loaded safely;
output paths stay in the chosen folder; topic names never become file names.

The source checks are static (the AST of every Python file of the three packages, their
launch files and the benchmarks), so they fail the moment someone adds an ``eval``, a
pickle or an unsafe YAML load - whatever the code path.
"""
from __future__ import annotations

import ast
import importlib
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.duration import Duration
from rclpy.qos import QoSProfile
from std_msgs.msg import Float64

from conftest import CONFIG, ROOT, node_env, scaled
from ctr_model.node.model_node import startup_check
from ctr_msgs_py.node import startup_problem
from ctr_msgs_py.param_file import ParameterFileError, load_parameters
from ctr_msgs_py import validate
from ctr_msgs_py.validate import CommandRejected

PACKAGES = ('ctr_msgs_py', 'ctr_model', 'ctr_rig_driver')
SOURCES = sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob('*.py')
                 if '/test/' not in str(p)) + sorted((ROOT / 'benchmarks').glob('*.py')) \
    + sorted((ROOT / 'studies').glob('*.py'))

FORBIDDEN_NAMES = {'eval', 'exec', 'compile', '__import__', 'execfile', 'input'}
FORBIDDEN_MODULES = {'pickle', 'cPickle', 'dill', 'marshal', 'shelve', 'jsonpickle'}
FORBIDDEN_ATTRS = {('yaml', 'unsafe_load'), ('yaml', 'full_load'), ('yaml', 'unsafe_load_all'),
                   ('yaml', 'full_load_all'), ('os', 'system'), ('os', 'popen'),
                   ('os', 'execv'), ('os', 'execvp'), ('os', 'execl')}
# Dynamic imports that are reviewed: the recorder imports the message class of a topic
# it records (see test_recorder_message_type_import_is_restricted below).
DYNAMIC_IMPORT_ALLOWED = {('ctr_rig_driver/ctr_rig_driver/bag/write.py', 'import_message_class'),
                          ('ctr_msgs_py/ctr_msgs_py/__init__.py', '__getattr__')}


def _dotted(node) -> str:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return f'{_dotted(node.value)}.{node.attr}'
    return ''


def _module_of(path: Path):
    rel = path.relative_to(ROOT)
    if rel.parts[0] in PACKAGES and len(rel.parts) > 2:
        return importlib.import_module('.'.join(rel.parts[1:]).removesuffix('.py'))
    return None


def _findings(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), str(path))
    rel = str(path.relative_to(ROOT))
    found = []
    functions = {}
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for inner in ast.walk(fn):
                functions.setdefault(id(inner), fn.name)
    # classes of this file derived (directly or not) from yaml.SafeLoader
    safe_classes: set[str] = set()
    classes = [c for c in ast.walk(tree) if isinstance(c, ast.ClassDef)]
    for _ in classes:
        for c in classes:
            bases = {_dotted(b) for b in c.bases}
            if bases & ({'yaml.SafeLoader', 'yaml.CSafeLoader', 'SafeLoader'} | safe_classes):
                safe_classes.add(c.name)
    for node in ast.walk(tree):
        where = f'{rel}:{getattr(node, "lineno", "?")}'
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else [
                node.module or '']
            for name in names:
                if name.split('.')[0] in FORBIDDEN_MODULES:
                    found.append(f'{where}: imports {name}')
        if not isinstance(node, ast.Call):
            continue
        name = _dotted(node.func)
        if name in FORBIDDEN_NAMES:
            found.append(f'{where}: calls {name}()')
        parts = tuple(name.rsplit('.', 1)) if '.' in name else ()
        if parts in FORBIDDEN_ATTRS:
            found.append(f'{where}: calls {name}()')
        if name.split('.')[0] in FORBIDDEN_MODULES:
            found.append(f'{where}: calls {name}()')
        if name in ('importlib.import_module', 'import_module', 'importlib.__import__'):
            if (rel, functions.get(id(node))) not in DYNAMIC_IMPORT_ALLOWED:
                found.append(f'{where}: dynamic import outside the reviewed places')
        for kw in node.keywords:
            if kw.arg == 'shell' and not (isinstance(kw.value, ast.Constant)
                                          and kw.value.value is False):
                found.append(f'{where}: {name}(shell=...)')
        if name in ('yaml.load', 'yaml.load_all'):
            loader = next((kw.value for kw in node.keywords if kw.arg == 'Loader'),
                          node.args[1] if len(node.args) > 1 else None)
            module = _module_of(path)
            cls = None
            if isinstance(loader, ast.Name) and loader.id in safe_classes:
                cls = yaml.SafeLoader
            elif isinstance(loader, ast.Name) and module is not None:
                cls = getattr(module, loader.id, None)
            elif loader is not None and _dotted(loader) in ('yaml.SafeLoader', 'yaml.CSafeLoader'):
                cls = yaml.SafeLoader
            safe = (yaml.SafeLoader, getattr(yaml, 'CSafeLoader', yaml.SafeLoader))
            if not (isinstance(cls, type) and issubclass(cls, safe)):
                found.append(f'{where}: {name}() without a SafeLoader')
    return found


def test_sources_are_scanned():
    rels = {str(p.relative_to(ROOT)) for p in SOURCES}
    for expected in ('ctr_msgs_py/ctr_msgs_py/param_file.py', 'ctr_model/ctr_model/node/model_node.py',
                     'ctr_rig_driver/ctr_rig_driver/nodes/recorder.py',
                     'ctr_msgs_py/ctr_msgs_py/validate.py', 'benchmarks/soak.py',
                     'studies/reading_prediction.py'):
        assert expected in rels


def test_nothing_is_evaluated_and_yaml_is_loaded_safely():
    findings = [f for path in SOURCES for f in _findings(path)]
    assert not findings, '\n'.join(findings)


def test_the_scanner_catches_what_it_must(tmp_path):
    bad = tmp_path / 'bad.py'
    bad.write_text('import pickle, yaml, subprocess, os\n'
                   'eval(x)\nexec(y)\nyaml.load(t)\nyaml.load(t, Loader=yaml.Loader)\n'
                   'yaml.unsafe_load(t)\nsubprocess.run(c, shell=True)\nos.system(c)\n'
                   'pickle.loads(b)\n')
    original = ROOT
    try:
        globals()['ROOT'] = tmp_path
        findings = _findings(bad)
    finally:
        globals()['ROOT'] = original
    text = '\n'.join(findings)
    for what in ('imports pickle', 'calls eval()', 'calls exec()', 'without a SafeLoader',
                 'yaml.unsafe_load', 'shell=', 'os.system', 'pickle.loads'):
        assert what in text, (what, text)
    assert text.count('without a SafeLoader') == 2


# --- YAML with python tags ------------------------------------------------------------------

def _python_tag_file(tmp_path, marker: Path) -> Path:
    path = tmp_path / 'evil.yaml'
    path.write_text(
        '/**:\n  ros__parameters:\n    tubes:\n      inner:\n'
        f'        precurvature: !!python/object/apply:os.system ["touch {marker}"]\n'
        f'    samples: !!python/object/new:subprocess.Popen [["touch", "{marker}"]]\n')
    return path


def test_params_loader_refuses_python_tags_in_one_line(tmp_path):
    marker = tmp_path / 'pwned'
    path = _python_tag_file(tmp_path, marker)
    with pytest.raises(ParameterFileError) as err:
        load_parameters(path, 'ctr_model')
    assert '\n' not in str(err.value) and 'not valid YAML' in str(err.value)
    problem = startup_problem('ctr_model', ['x', '--ros-args', '--params-file', str(path)],
                              startup_check)
    assert problem and 'not valid YAML' in problem and '\n' not in problem
    assert not marker.exists()


@pytest.mark.parametrize('module, name', [('ctr_model.node.model_node', 'ctr_model'),
                                          ('ctr_rig_driver.nodes.rig_driver', 'ctr_rig_driver')])
def test_nodes_refuse_python_tags_exit_2_one_line(module, name, start_process, tmp_path):
    marker = tmp_path / 'pwned'
    path = _python_tag_file(tmp_path, marker)
    proc = start_process('-m', module, '--ros-args', '--params-file', str(path))
    proc.wait_exit(30)
    assert proc.stop() == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f'{name}: ') and 'not valid YAML' in lines[0]
    assert not marker.exists()


def test_analysis_config_refuses_python_tags(tmp_path):
    from ctr_model.params import load_tube_set
    marker = tmp_path / 'pwned'
    with pytest.raises(Exception) as err:
        load_tube_set(_python_tag_file(tmp_path, marker))
    assert 'not valid YAML' in str(err.value)
    assert not marker.exists()


# --- names from messages are data, never code or paths --------------------------------------

@settings(max_examples=300, deadline=None)
@given(name=st.text(max_size=400))
def test_a_hostile_joint_name_is_one_escaped_line(name):
    from sensor_msgs.msg import JointState
    try:
        validate.from_joint_state(JointState(name=[name], position=[0.0]), (-0.1, 0.1))
    except CommandRejected as exc:
        text = str(exc)
        assert '\n' not in text and '\r' not in text and len(text) < 300, text
        assert '\x1b' not in text          # no terminal escape sequences reach the log
    else:
        assert name in ('inner_rotation', 'inner_translation')


def test_recorder_message_type_import_is_restricted():
    """A type name comes from any DDS peer: only an installed pkg/msg/Name is imported."""
    code = ('import sys; sys.path[:0] = ' + repr([str(ROOT / p) for p in PACKAGES]) + '\n'
            'from ctr_rig_driver.bag.write import import_message_class\n'
            'for t in ("this/msg/Zen", "os/path", "antigravity/msg/X"):\n'
            '    try:\n        import_message_class(t)\n'
            '    except Exception:\n        pass\n'
            'print("imported:", sorted(m for m in ("this", "antigravity") if m in sys.modules))\n')
    proc = subprocess.run([sys.executable, '-c', code], env=node_env(BROWSER='true'),
                          capture_output=True, text=True, timeout=scaled(60))
    assert 'imported: []' in proc.stdout, proc.stdout
    from ctr_rig_driver.bag.write import import_message_class
    from std_msgs.msg import Float64
    assert import_message_class('std_msgs/msg/Float64') is Float64


# --- output paths ---------------------------------------------------------------------------

RECORDER = ('-m', 'ctr_rig_driver.nodes.recorder')


@pytest.mark.parametrize('output', ['..', '{tmp}', '{tmp}/link', '{tmp}/dangling', '/'],
                         ids=['dotdot', 'existing-absolute', 'symlink', 'dangling-symlink',
                              'root'])
def test_recorder_never_writes_into_an_existing_place(output, start_process, tmp_path):
    outside = tmp_path / 'outside'
    outside.mkdir()
    (tmp_path / 'link').symlink_to(outside)
    (tmp_path / 'dangling').symlink_to(tmp_path / 'nowhere')
    cwd = tmp_path / 'work'
    cwd.mkdir()
    before = sorted(p.name for p in tmp_path.iterdir())
    proc = start_process(*RECORDER, '--ros-args', '-p', f'output:={output.format(tmp=tmp_path)}',
                         cwd=cwd)
    proc.wait_exit(30)
    assert proc.stop() == 2, proc.stdout + proc.stderr
    [line] = proc.stderr.strip().splitlines()
    assert line.startswith('ctr_recorder: output: ') and 'Traceback' not in proc.stderr, line
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert list(outside.iterdir()) == [] and not (tmp_path / 'nowhere').exists()
    assert list(cwd.iterdir()) == []


@pytest.mark.parametrize('output', ['..', '/', '{tmp}'])
def test_experiment_refuses_an_existing_output_folder(output, tmp_path):
    proc = subprocess.run([sys.executable, '-m', 'ctr_rig_driver.experiment', '--config',
                           str(CONFIG), '--output', output.format(tmp=tmp_path)],
                          env=node_env(), cwd=tmp_path, capture_output=True, text=True,
                          timeout=scaled(60))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'already exists' in proc.stderr and 'Traceback' not in proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_analysis_outputs_stay_in_the_output_folder(tmp_path):
    from ctr_rig_driver.analysis import report as analyze
    for name in analyze.OUTPUT_FILES.values():
        assert analyze._inside(tmp_path, name).parent == tmp_path.resolve()
    for name in ('../x.csv', '/etc/passwd', 'sub/../../x', '..'):
        with pytest.raises(analyze.AnalysisError):
            analyze._inside(tmp_path, name)


def test_topic_names_never_become_file_names(start_process, ros_client, tmp_path):
    """Whatever topics the recorder records, it writes exactly bag.mcap and metadata.yaml
    inside its output folder, and nothing anywhere else."""
    out = tmp_path / 'run' / 'bag'
    cwd = tmp_path / 'work'
    cwd.mkdir()
    recorder = start_process(*RECORDER, '--ros-args', '-p', f'output:={out}',
                             '-p', 'status_period:=0.0', cwd=cwd)
    topics = ['/ctr/a/b/c/d', '/ctr/x__y', '/ctr/metadata', '/ctr/bag', '/ctr/etc/passwd',
              '/ctr/' + 'n' * 200]
    qos = QoSProfile(depth=100)
    pubs = [ros_client.node.create_publisher(Float64, t, qos) for t in topics]
    assert ros_client.wait_for(lambda: all(p.get_subscription_count() for p in pubs)
                               or not recorder.alive(), 20.0), recorder.stdout
    for i in range(5):
        for p in pubs:
            p.publish(Float64(data=float(i)))
    assert all(p.wait_for_all_acked(Duration(seconds=5.0)) for p in pubs)
    assert recorder.stop(signal.SIGINT) == 0, recorder.stderr
    files = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob('*'))
    assert files == ['run', 'run/bag', 'run/bag/bag.mcap', 'run/bag/metadata.yaml', 'work'], files
    from ctr_rig_driver.bag import read as bagio
    assert bagio.topic_counts(out) == {t: 5 for t in topics}
    assert os.listdir(cwd) == []
