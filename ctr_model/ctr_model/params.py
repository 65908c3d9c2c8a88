"""ROS 2 parameter files and node parameters -> TubeSet; the core stays ROS-free.

A parameter file is the ROS 2 format: node name (or the wildcard ``/**``) ->
``ros__parameters`` -> nested parameters. Sections that apply to a node are merged in
file order, a node's own section over the wildcard, as ROS does. Parameter names are
flattened with dots (``tubes.outer.outer_diameter``), exactly as a node declares them.
"""
from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, Mapping

import yaml

from .mechanics.tubes import TUBE_FIELDS, Tube, TubeError, TubeSet

__all__ = ['ParameterFileError', 'load_parameters', 'array_problem', 'tube_set_from_parameters', 'load_tube_set',
           'tube_parameter_names', 'TUBE_PREFIXES', 'flatten', 'node_matches']

TUBE_PREFIXES = ('tubes.outer', 'tubes.inner')
WILDCARDS = ('/**', '**')


class RosYamlLoader(yaml.SafeLoader):
    """SafeLoader that reads 7.0e10 as a float, as ROS's parameter parser does
    (YAML 1.1 wants a sign in the exponent and would give a string)."""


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


def tube_parameter_names() -> list[str]:
    """Every tube parameter a node declares, dotted."""
    return [f'{prefix}.{name}' for prefix in TUBE_PREFIXES for name in TUBE_FIELDS] + ['translation_limits']


def flatten(values: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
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
    one type (so ``[-0.1, 0]`` fails in rcl with a multi-line error; write ``0.0``)."""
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
    """The flattened parameters that ``node_name`` would get from the file at ``path``.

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
                raise ParameterFileError(f'params-file {path}: ros__parameters of {section!r} is not a mapping')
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


def _number(name: str, value: Any) -> float:
    # ROS users write 1 for 1.0; a bool or a string is a mistake worth naming.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TubeError(name, f'expected a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise TubeError(name, f'must be finite, got {value}')
    return value


def tube_set_from_parameters(params: Mapping[str, Any]) -> TubeSet:
    """TubeSet from flattened parameters (``tubes.outer.*``, ``tubes.inner.*``, ``translation_limits``)."""
    tubes = {}
    for prefix in TUBE_PREFIXES:
        present = {k[len(prefix) + 1:]: v for k, v in params.items() if k.startswith(prefix + '.')}
        unknown = sorted(set(present) - set(TUBE_FIELDS))
        if unknown:
            raise TubeError(f'{prefix}.{unknown[0]}', 'unknown tube parameter')
        values = {name: _number(f'{prefix}.{name}', v) for name, v in present.items()}
        tubes[prefix] = Tube.from_mapping(values, prefix=prefix)
    limits = params.get('translation_limits', (-0.1, 0.1))
    if isinstance(limits, (str, bytes)) or not hasattr(limits, '__len__') or len(limits) != 2:
        raise TubeError('translation_limits', f'expected [lower, upper], got {limits!r}')
    limits = tuple(_number('translation_limits', v) for v in limits)
    return TubeSet(tubes['tubes.outer'], tubes['tubes.inner'], limits)


def load_tube_set(path, node_name: str | None = None) -> TubeSet:
    """The tube set a node (or a tool, with the wildcard section) reads from a parameter file."""
    return tube_set_from_parameters(load_parameters(path, node_name))
