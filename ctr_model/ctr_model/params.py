"""Parameter files and node parameters -> TubeSet or TubeStack; no rclpy (the core stays ROS-free).

Two tubes: ``tubes.outer.<field>`` and ``tubes.inner.<field>`` for every field of
:class:`~ctr_model.mechanics.Tube`, and ``translation_limits`` (m, the inner tube's), as
every node declares them and as ``config/rig.yaml`` writes them: a TubeSet. N tubes:
``tubes.names`` (outermost first) and, per name, ``tubes.<name>.<field>``,
``tubes.<name>.translation_limits`` and optionally ``tubes.<name>.density`` (kg/m^3), as
``config/three_tubes.yaml`` writes them: a TubeStack (docs/model.md §14.1).
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

from ctr_msgs_py.param_file import ParameterFileError, load_parameters

from .mechanics import (DEFAULT_TRANSLATION_LIMITS, TUBE_FIELDS, Tube, TubeError, TubeSet, TubeStack,
                        finite_number)

__all__ = ['ParameterFileError', 'TUBE_PREFIXES', 'tube_parameter_names',
           'tube_set_from_parameters', 'tube_stack_from_parameters', 'is_stack', 'load_tube_set',
           'default_params_file', 'default_tube_parameters', 'STACK_FIELDS']

STACK_FIELDS = TUBE_FIELDS + ('translation_limits', 'density')
"""Per-tube parameters of an N-tube file: the Tube fields, the tube's range and its density."""

TUBE_PREFIXES = ('tubes.outer', 'tubes.inner')
PACKAGE = 'ctr_model'


def tube_parameter_names() -> list[str]:
    """Every tube parameter a node declares, dotted."""
    return [f'{prefix}.{name}' for prefix in TUBE_PREFIXES for name in TUBE_FIELDS] + ['translation_limits']


def default_params_file() -> Path:
    """The rig's parameter file: ``config/rig.yaml`` of the working tree when this module
    runs from it, else the one installed with this package (``share/ctr_model/config``).
    Every node, tool and test finds the configuration here.
    """
    source = Path(__file__).resolve().parents[2] / 'config' / 'rig.yaml'
    if source.is_file():
        return source
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        return Path(get_package_share_directory(PACKAGE)) / 'config' / 'rig.yaml'
    except (PackageNotFoundError, ValueError, KeyError):
        raise ParameterFileError(f'params-file: rig.yaml is neither at {source} nor in the '
                                 f'{PACKAGE} share folder (is AMENT_PREFIX_PATH set?)') from None


@lru_cache(maxsize=1)
def default_tube_parameters() -> dict[str, Any]:
    """The tube parameters of :func:`default_params_file` (the paper's rig): the defaults
    of a node started without a parameter file.
    """
    values = load_parameters(default_params_file())
    names = set(tube_parameter_names())
    return {k: v for k, v in values.items() if k in names}


def tube_set_from_parameters(params: Mapping[str, Any]) -> TubeSet:
    """TubeSet from flattened parameters (``tubes.outer.*``, ``tubes.inner.*``, ``translation_limits``)."""
    tubes = {}
    for prefix in TUBE_PREFIXES:
        present = {k[len(prefix) + 1:]: v for k, v in params.items() if k.startswith(prefix + '.')}
        unknown = sorted(set(present) - set(TUBE_FIELDS))
        if unknown:
            raise TubeError(f'{prefix}.{unknown[0]}', 'unknown tube parameter')
        values = {name: finite_number(f'{prefix}.{name}', v) for name, v in present.items()}
        tubes[prefix] = Tube.from_mapping(values, prefix=prefix)
    limits = params.get('translation_limits', DEFAULT_TRANSLATION_LIMITS)
    if isinstance(limits, (str, bytes)) or not hasattr(limits, '__len__') or len(limits) != 2:
        raise TubeError('translation_limits', f'expected [lower, upper], got {limits!r}')
    limits = tuple(finite_number('translation_limits', v) for v in limits)
    return TubeSet(tubes['tubes.outer'], tubes['tubes.inner'], limits)


def tube_stack_from_parameters(params: Mapping[str, Any]) -> TubeStack:
    """TubeStack from flattened parameters (``tubes.names``, ``tubes.<name>.*``)."""
    names = params.get('tubes.names')
    if isinstance(names, (str, bytes)) or not isinstance(names, (list, tuple)) or not names:
        raise TubeError('tubes.names', f'expected a list of tube names, outermost first, got {names!r}')
    known = {str(n) for n in names} | {'names'}
    for key in params:
        if key.startswith('tubes.') and key.split('.')[1] not in known:
            raise TubeError(key, f'{key.split(".")[1]!r} is not in tubes.names')
    if 'translation_limits' in params:
        raise TubeError('translation_limits', 'an N-tube file gives each tube its own '
                        'tubes.<name>.translation_limits')
    tubes: dict[str, Any] = {'names': list(names)}
    for name in names:
        if not isinstance(name, str):
            raise TubeError('tubes.names', f'expected names, got {name!r}')
        prefix = f'tubes.{name}'
        present = {k[len(prefix) + 1:]: v for k, v in params.items() if k.startswith(prefix + '.')}
        unknown = sorted(set(present) - set(STACK_FIELDS))
        if unknown:
            raise TubeError(f'{prefix}.{unknown[0]}', 'unknown tube parameter')
        values: dict[str, Any] = {}
        for field, value in present.items():
            if field == 'translation_limits':
                if isinstance(value, (str, bytes)) or not hasattr(value, '__len__') or len(value) != 2:
                    raise TubeError(f'{prefix}.translation_limits', f'expected [lower, upper], got {value!r}')
                values[field] = [finite_number(f'{prefix}.translation_limits', v) for v in value]
            else:
                values[field] = finite_number(f'{prefix}.{field}', value)
        tubes[name] = values
    return TubeStack.from_mapping({'tubes': tubes})


def is_stack(params: Mapping[str, Any]) -> bool:
    """Whether flattened parameters describe N tubes (``tubes.names``)."""
    return 'tubes.names' in params


def load_tube_set(path=None, node_name: str | None = None) -> TubeSet | TubeStack:
    """The tubes a node (or a tool, with the wildcard section) reads from a parameter file
    (default :func:`default_params_file`): a TubeSet for a two-tube file (tubes.outer,
    tubes.inner), a TubeStack for an N-tube file (tubes.names).
    """
    params = load_parameters(path or default_params_file(), node_name)
    return tube_stack_from_parameters(params) if is_stack(params) else tube_set_from_parameters(params)
