"""ROS 2 parameter files and ``--ros-args`` values, read as rcl reads them (pure Python).

A parameter file maps a node name (or the wildcard ``/**``) to ``ros__parameters`` and
nested parameters. Sections that apply to a node are merged in file order, as ROS does.
Names are flattened with dots (``tubes.outer.outer_diameter``), as a node declares them.

Nodes read their files here before rcl does because rcl reports a bad file as a long
traceback and silently ignores a file whose sections all name other nodes, and drops a
``-p`` value whose type differs from the file's: each is one line and exit 2 instead.
"""
from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

__all__ = ['ParameterFileError', 'RosYamlLoader', 'flatten', 'array_problem', 'node_matches',
           'load_parameters', 'RosArguments', 'ros_arguments']

WILDCARDS = ('/**', '**')


class RosYamlLoader(yaml.SafeLoader):
    """SafeLoader that reads 7.0e10 as a float, as ROS's parameter parser does
    (YAML 1.1 wants a sign in the exponent and would give a string).
    """


RosYamlLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'''^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$''', re.X),
    list('-+0123456789.'))


class ParameterFileError(ValueError):
    """A parameter file that cannot be used; ``str()`` is one line naming the file."""


def flatten(values: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested parameters -> ``{'a.b.c': value}``."""
    out: dict[str, Any] = {}
    for key, value in values.items():
        name = f'{prefix}.{key}' if prefix else str(key)
        if isinstance(value, Mapping):
            out.update(flatten(value, name))
        else:
            out[name] = value
    return out


def array_problem(name: str, value: Any) -> str | None:
    """Why rcl would refuse this array parameter, or None: rcl's parser wants every item of
    one type (so ``[-0.1, 0]`` fails in rcl with a multi-line error; write ``0.0``).
    """
    if not isinstance(value, list):
        return None
    kinds = {bool if isinstance(v, bool) else type(v) for v in value}
    if not kinds <= {bool, int, float, str}:
        return f'{name}: an array may hold only numbers, booleans or strings, got {value!r}'
    if kinds == {int, float}:
        return f'{name}: {value!r} mixes integers and floats (write 0 as 0.0: ROS arrays hold one type)'
    if len(kinds) > 1:
        return f'{name}: {value!r} mixes types (ROS arrays hold one type)'
    return None


def node_matches(section: str, node_name: str | None, namespace: str = '/') -> bool:
    """Whether a file section (``/**``, ``/name``, ``name``, ``/ns/name``, ``/**/name``) applies."""
    if section in WILDCARDS:
        return True
    if node_name is None:
        return False
    full = (namespace.rstrip('/') + '/' + node_name) if namespace else '/' + node_name
    return section in (node_name, '/' + node_name, full, '/**/' + node_name)


def load_parameters(path, node_name: str | None = None, namespace: str = '/') -> dict[str, Any]:
    """The flattened parameters that ``node_name`` gets from the file at ``path``
    (``None``: the wildcard sections only).

    Raises ParameterFileError for a missing or unreadable file, bad YAML, a file without
    ``ros__parameters``, or one whose sections all name other nodes.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ParameterFileError(f'params-file {path}: no such file') from None
    except OSError as err:
        raise ParameterFileError(f'params-file {path}: cannot read ({err.strerror})') from None
    try:
        document = yaml.load(text, Loader=RosYamlLoader)  # a SafeLoader: never constructs objects
    except yaml.YAMLError as err:
        mark = getattr(err, 'problem_mark', None)
        where = f' at line {mark.line + 1}' if mark is not None else ''
        raise ParameterFileError(f'params-file {path}: not valid YAML{where}') from None
    if not isinstance(document, Mapping) or not document:
        raise ParameterFileError(f'params-file {path}: expected node sections with ros__parameters')
    merged: dict[str, Any] = {}
    matched = []
    for section, body in document.items():
        if not isinstance(body, Mapping) or 'ros__parameters' not in body:
            raise ParameterFileError(f'params-file {path}: section {section!r} has no ros__parameters')
        if node_matches(str(section), node_name, namespace):
            params = body['ros__parameters']
            if params is None:
                continue
            if not isinstance(params, Mapping):
                raise ParameterFileError(f'params-file {path}: ros__parameters of {section!r} '
                                         'is not a mapping')
            flat = flatten(params)
            for name, value in flat.items():
                problem = array_problem(name, value)
                if problem:
                    raise ParameterFileError(f'params-file {path}: {problem}')
            merged.update(flat)
            matched.append(section)
    if not matched:
        names = ', '.join(repr(str(s)) for s in document)
        who = f'node {node_name!r}' if node_name else 'any node (no /** section)'
        raise ParameterFileError(f'params-file {path}: no section applies to {who} (sections: {names})')
    return merged


@dataclass(frozen=True)
class RosArguments:
    """What the ``--ros-args`` sections of a command line say about parameters."""

    params_files: tuple[str, ...] = ()
    overrides: dict = field(default_factory=dict)   # -p name:=value, values read as YAML
    node_name: str | None = None                    # -r __node:=name
    namespace: str | None = None                    # -r __ns:=/ns
    problem: str | None = None

    def parameters(self, node_name: str) -> dict[str, Any]:
        """The parameters the node gets: its files' sections merged, then the ``-p`` values
        (rcl applies those last). Raises ParameterFileError.
        """
        merged: dict[str, Any] = {}
        for path in self.params_files:
            merged.update(load_parameters(path, self.node_name or node_name,
                                          self.namespace or '/'))
        merged.update(self.overrides)
        return merged


def ros_arguments(argv: Sequence[str]) -> RosArguments:
    """``--params-file``, ``-p`` and the node-name and namespace remaps of ``argv``."""
    args: list[str] = []
    inside = False
    for arg in argv:
        if arg == '--ros-args':
            inside = True
        elif arg == '--' and inside:
            inside = False
        elif inside:
            args.append(arg)
    files: list[str] = []
    overrides: dict[str, Any] = {}
    name = namespace = None
    i = 0
    while i < len(args):
        flag = args[i]
        value = args[i + 1] if i + 1 < len(args) else None
        if flag == '--params-file':
            if value is None or value.startswith('-'):
                return RosArguments(tuple(files), overrides, name, namespace,
                                    '--params-file: expected a file name after it')
            files.append(value)
        elif flag in ('-p', '--param') and value is not None and ':=' in value:
            key, _, text = value.partition(':=')
            key = key.rsplit(':', 1)[-1]   # [node_name:]param:=value
            try:
                overrides[key] = yaml.load(text, Loader=RosYamlLoader)
            except yaml.YAMLError:
                overrides[key] = text
        elif flag in ('-r', '--remap') and value is not None:
            lhs, _, rhs = value.partition(':=')
            key = lhs.rsplit(':', 1)[-1]   # [node_name:]__node:=new_name
            if key in ('__node', '__name'):
                name = rhs
            elif key == '__ns':
                namespace = rhs if rhs.startswith('/') else '/' + rhs
        else:
            i += 1
            continue
        i += 2
    return RosArguments(tuple(files), overrides, name, namespace)
