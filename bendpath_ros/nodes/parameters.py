"""ROS parameters generated from configuration dataclasses, and the YAML files from them.

Config dataclasses follow the project convention: every field has
``metadata={'description': ..., 'range': (lo, hi)}`` (range optional for non-numeric
fields), nested dataclasses group stages.  :func:`flatten` turns an instance into
:class:`ParamSpec` s named ``<prefix>.<field>[.<subfield>...]``; the node declares each
with a ParameterDescriptor (type, description, range), so a value of the wrong type or
outside the range is refused by rclpy itself with its reason, and :func:`rebuild`
re-creates the dataclass from new values so the dataclass' own validation
(``__post_init__``) can refuse the rest.  :func:`render_yaml` writes ``config/*.yaml``
from the same specs, and a test checks the committed files are in sync.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: name, default, description, optional range and ROS type."""

    name: str
    default: Any
    description: str
    range: tuple[float, float] | None
    type: int


def _ros_type(annotation: Any, value: Any) -> int:
    text = str(annotation).replace(' ', '')
    if isinstance(value, bool) or text == 'bool':
        return ParameterType.PARAMETER_BOOL
    if text == 'int' or (isinstance(value, int) and text not in ('float',)):
        return ParameterType.PARAMETER_INTEGER
    if text == 'float' or isinstance(value, float):
        return ParameterType.PARAMETER_DOUBLE
    if isinstance(value, str):
        return ParameterType.PARAMETER_STRING
    if isinstance(value, (tuple, list)):
        if all(isinstance(v, bool) for v in value) and value:
            return ParameterType.PARAMETER_BOOL_ARRAY
        if 'int' in text and 'float' not in text:
            return ParameterType.PARAMETER_INTEGER_ARRAY
        if all(isinstance(v, str) for v in value) and value:
            return ParameterType.PARAMETER_STRING_ARRAY
        return ParameterType.PARAMETER_DOUBLE_ARRAY
    raise TypeError(f'no ROS parameter type for {annotation} = {value!r}')


def flatten(config: Any, prefix: str = '') -> list[ParamSpec]:
    """Return the parameters of a (possibly nested) config dataclass instance.

    Nested dataclass fields become name prefixes: ``prefix.stage.field``.
    """
    specs: list[ParamSpec] = []
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        name = f'{prefix}.{f.name}' if prefix else f.name
        if dataclasses.is_dataclass(value):
            specs.extend(flatten(value, name))
            continue
        if value is None:  # ROS parameters have no None: optional fields stay at None
            continue
        meta = f.metadata or {}
        rng = meta.get('range')
        ros_type = _ros_type(f.type, value)
        if isinstance(value, (tuple, list)):
            # A mixed tuple such as (first, last, count) travels as a double array; rebuild()
            # gives each element its original Python type back.
            value = [float(v) for v in value] \
                if ros_type == ParameterType.PARAMETER_DOUBLE_ARRAY else list(value)
        specs.append(ParamSpec(name, value, str(meta.get('description', f.name)),
                               tuple(rng) if rng is not None else None, ros_type))
    return specs


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """Return the ParameterDescriptor (type, description, range) of a spec."""
    desc = ParameterDescriptor(name=spec.name, type=spec.type, description=spec.description)
    if spec.range is not None:
        lo, hi = spec.range
        if spec.type in (ParameterType.PARAMETER_INTEGER,
                         ParameterType.PARAMETER_INTEGER_ARRAY):
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        elif spec.type in (ParameterType.PARAMETER_DOUBLE,
                           ParameterType.PARAMETER_DOUBLE_ARRAY):
            desc.floating_point_range = [
                FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
        desc.additional_constraints = f'range [{lo}, {hi}]'
    return desc


def _like(current: tuple, new: Any) -> tuple:
    """Return ``new`` as a tuple whose elements have the types of ``current``'s elements."""
    new = tuple(new)
    if len(new) != len(current):
        return new  # rebuild() reports the wrong length of a fixed-length tuple
    return tuple(type(c)(v) if isinstance(c, (int, float)) and not isinstance(c, bool)
                 else v for c, v in zip(current, new, strict=True))


def _fixed_length(f: dataclasses.Field) -> bool:
    """Tell whether a tuple field has a fixed number of elements.

    ``tuple[float, float]`` has, ``tuple[float, ...]`` has not; the annotation may be a
    string (postponed evaluation).
    """
    return '...' not in (f.type if isinstance(f.type, str) else repr(f.type))


#: Parameters every rclpy node takes besides its own (never reported as unknown).
ROS_OWN_PARAMETERS = ('use_sim_time', 'start_type_description_service')


def unknown_parameters(names: Iterable[str], known: Iterable[str]) -> list[str]:
    """Describe the ``names`` a node does not have, each with the closest known name.

    ROS's own parameters (:data:`ROS_OWN_PARAMETERS`, ``qos_overrides.*``) are not
    reported.  Returns e.g. ``["'safe_sped' (did you mean 'safe_speed'?)"]``; empty when
    every name is known.  A ``pipeline.<field>`` name (a ROS parameter of earlier
    releases) is pointed to the pipeline file.
    """
    import difflib
    known = sorted(set(known))
    out = []
    for name in sorted(set(names) - set(known)):
        if name in ROS_OWN_PARAMETERS or name.startswith('qos_overrides.'):
            continue
        if name.startswith('pipeline.'):
            out.append(f"{name!r} (now {name[len('pipeline.'):]!r} of the pipeline file "
                       'that pipeline_config names)')
            continue
        close = difflib.get_close_matches(name, known, n=1)
        out.append(f'{name!r}' + (f' (did you mean {close[0]!r}?)' if close else ''))
    return out


def rebuild(config: Any, values: Mapping[str, Any], prefix: str = '') -> Any:
    """Return a copy of ``config`` with the parameters in ``values`` replaced.

    ``values`` maps full parameter names (as :func:`flatten` makes them) to new values;
    names not under ``prefix`` are ignored.  Raises whatever the dataclass validation
    raises (``ValueError`` / ``TypeError``) for an invalid combination.
    """
    changes: dict[str, Any] = {}
    for f in dataclasses.fields(config):
        name = f'{prefix}.{f.name}' if prefix else f.name
        current = getattr(config, f.name)
        if dataclasses.is_dataclass(current):
            if any(k.startswith(name + '.') for k in values):
                changes[f.name] = rebuild(current, values, name)
        elif name in values:
            new = values[name]
            if isinstance(current, tuple):
                new = _like(current, new)
                if _fixed_length(f) and len(new) != len(current):
                    raise ValueError(f'{name}: expected {len(current)} values, got {len(new)}')
            elif isinstance(current, float) and isinstance(new, int) \
                    and not isinstance(new, bool):
                new = float(new)
            changes[f.name] = new
    return dataclasses.replace(config, **changes) if changes else config


def dotted(params: Mapping, prefix: str = '') -> dict:
    """Flatten nested maps to ``{dotted.name: value}`` (a YAML file's view of parameters)."""
    out: dict = {}
    for key, value in params.items():
        name = f'{prefix}.{key}' if prefix else str(key)
        if isinstance(value, Mapping):
            out.update(dotted(value, name))
        else:
            out[name] = value
    return out


def check_value(spec: ParamSpec, value: Any) -> str | None:
    """Return why ``value`` (from a file) does not fit ``spec``'s type and range, or None.

    The checks rclpy makes for a declared parameter: the ROS type (an integer may stand
    for a float, as on the command line) and the range, element by element for arrays.
    """
    from rclpy.parameter import Parameter
    try:
        given = Parameter.Type.from_parameter_value(value).value
    except TypeError:
        return f'{value!r} is not a parameter value'
    numeric = {(ParameterType.PARAMETER_INTEGER, ParameterType.PARAMETER_DOUBLE),
               (ParameterType.PARAMETER_INTEGER_ARRAY, ParameterType.PARAMETER_DOUBLE_ARRAY)}
    if given != spec.type and (given, spec.type) not in numeric:
        return (f'{value!r} is {_TYPE_WORDS.get(given, "?")}, expected '
                f'{_TYPE_WORDS.get(spec.type, "?")}')
    if spec.range is not None and spec.type in (
            ParameterType.PARAMETER_INTEGER, ParameterType.PARAMETER_DOUBLE,
            ParameterType.PARAMETER_INTEGER_ARRAY, ParameterType.PARAMETER_DOUBLE_ARRAY):
        values = value if isinstance(value, (list, tuple)) else [value]
        if not all(spec.range[0] <= v <= spec.range[1] for v in values):
            return f'{value!r} is outside its range [{spec.range[0]}, {spec.range[1]}]'
    return None


def _yaml_value(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ('.inf' if value > 0 else '-.inf')
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_yaml_value(v) for v in value) + ']'
    return str(value)


def render_yaml(specs: Iterable[ParamSpec], header: str,
                commented: tuple[str, ...] = (), ros_file: bool = True) -> str:
    """Render a ROS 2 parameter file for ``specs`` with one comment line per parameter.

    The file applies to any node name (``/**``), so it works under namespaces and
    renames; dotted names become nested maps, as rcl's YAML parser expects.  Parameters
    whose name starts with a prefix in ``commented`` are listed commented out (name,
    default, description), so that their defaults keep coming from the code and the
    user uncomments what they want to override.  ``ros_file=False`` writes the nested
    maps alone, without the ``/**: ros__parameters:`` levels (the pipeline file).
    """
    lines = [f'# {line}' if line else '#' for line in header.splitlines()]
    if ros_file:
        lines += ['/**:', '  ros__parameters:']
    base = '    ' if ros_file else ''
    opened: list[str] = []
    opened_commented = False
    for spec in specs:
        *groups, leaf = spec.name.split('.')
        is_commented = spec.name.startswith(commented) if commented else False
        if is_commented != opened_commented:
            opened, opened_commented = [], is_commented
        lead = base + '# ' if is_commented else base
        common = 0
        while common < min(len(groups), len(opened)) and groups[common] == opened[common]:
            common += 1
        opened = opened[:common]
        for group in groups[common:]:
            lines.append(lead + '  ' * len(opened) + f'{group}:')
            opened.append(group)
        indent = lead + '  ' * len(opened)
        rng = f' [{spec.range[0]}, {spec.range[1]}]' if spec.range is not None else ''
        lines.append(f'{indent}# {spec.description}{rng}')
        lines.append(f'{indent}{leaf}: {_yaml_value(spec.default)}')
    return '\n'.join(lines) + '\n'


class StartupParameterError(ValueError):
    """A start-up parameter value the node cannot run with; the message names it."""


_TYPE_WORDS = {
    ParameterType.PARAMETER_BOOL: 'a bool', ParameterType.PARAMETER_INTEGER: 'an integer',
    ParameterType.PARAMETER_DOUBLE: 'a float', ParameterType.PARAMETER_STRING: 'a string',
    ParameterType.PARAMETER_BYTE_ARRAY: 'a byte array',
    ParameterType.PARAMETER_BOOL_ARRAY: 'a list of bools',
    ParameterType.PARAMETER_INTEGER_ARRAY: 'a list of integers',
    ParameterType.PARAMETER_DOUBLE_ARRAY: 'a list of floats',
    ParameterType.PARAMETER_STRING_ARRAY: 'a list of strings',
}


def _refusal(spec: ParamSpec, value: Any) -> str:
    """Say why rclpy refused ``value`` for ``spec`` at declaration: its type or range."""
    why = check_value(spec, value) or f'{value!r} refused'
    return f"invalid start-up parameter '{spec.name}': {why}"


def _floats_from_ints(node, specs: Iterable[ParamSpec]) -> None:
    """Let a start-up integer stand for a float parameter (``-p min_evidence:=1``).

    rcl parses ``1`` as an integer and rclpy refuses it for a double parameter; the
    value is meant as 1.0, so the start-up override is converted before declaration.
    """
    from rclpy.parameter import Parameter
    overrides = getattr(node, '_parameter_overrides', None)
    if not overrides:
        return
    for spec in specs:
        given = overrides.get(spec.name)
        if given is not None and spec.type == ParameterType.PARAMETER_DOUBLE \
                and given.type_ == Parameter.Type.INTEGER:
            overrides[spec.name] = Parameter(spec.name, Parameter.Type.DOUBLE,
                                             float(given.value))


class ParameterBinding:
    """Declare a node's parameters from config dataclasses and keep the configs current.

    Parameters
    ----------
    node : rclpy.node.Node
    groups : mapping of str to (prefix, config)
        Each config dataclass instance with the name prefix of its parameters ('' = top
        level).  Names must not collide across groups.
    read_only : set of str
        Parameters that cannot change at run time (e.g. QoS: set at start-up only).
    on_change : callable
        Called with ``{group: new config}`` of the groups a successful change touched.

    Start-up values (``--params-file``, ``-p``) go through the same validation; an invalid
    start-up value (wrong type, out of range, refused by the config's own validation)
    raises :class:`StartupParameterError` naming the parameter.
    """

    def __init__(self, node, groups: Mapping[str, tuple[str, Any]],
                 read_only: Iterable[str] = (), on_change=None) -> None:
        self._node = node
        self._on_change = on_change
        self.prefixes = {g: p for g, (p, _) in groups.items()}
        self.configs = {g: c for g, (_, c) in groups.items()}
        self.specs: dict[str, list[ParamSpec]] = {
            g: flatten(c, p) for g, (p, c) in groups.items()}
        read_only = set(read_only)
        names = [s.name for specs in self.specs.values() for s in specs]
        if len(names) != len(set(names)):
            raise ValueError(f'parameter names collide: {sorted(names)}')
        _floats_from_ints(node, [s for specs in self.specs.values() for s in specs])
        for specs in self.specs.values():
            for spec in specs:
                desc = descriptor(spec)
                desc.read_only = spec.name in read_only
                try:
                    node.declare_parameter(spec.name, spec.default, desc)
                except (InvalidParameterTypeException, InvalidParameterValueException):
                    overrides = getattr(node, '_parameter_overrides', None) or {}
                    given = overrides.get(spec.name)
                    raise StartupParameterError(_refusal(
                        spec, given.value if given is not None else None)) from None
        # rclpy keeps start-up values for names nobody declares and says nothing: a
        # misspelt name in a params file would leave the default in place unnoticed
        unknown = unknown_parameters(getattr(node, '_parameter_overrides', None) or {}, names)
        if unknown:
            node.get_logger().warning(
                'start-up parameters this node does not have, ignored: ' + ', '.join(unknown)
                + ' (docs/parameters.md lists the parameters)')
        current = {n: node.get_parameter(n).value for n in names}
        for group in self.configs:
            try:
                self.configs[group] = rebuild(self.configs[group], current,
                                              self.prefixes[group])
            except (TypeError, ValueError) as exc:
                raise StartupParameterError(f'invalid start-up parameters: {exc}') from None
        node.add_on_set_parameters_callback(self._on_set)

    def all_specs(self) -> list[ParamSpec]:
        """Every parameter spec, in declaration order."""
        return [s for specs in self.specs.values() for s in specs]

    def _on_set(self, params):
        from rcl_interfaces.msg import SetParametersResult
        values = {p.name: p.value for p in params}
        changed = {}
        for group, config in self.configs.items():
            names = {s.name for s in self.specs[group]}
            if not names & values.keys():
                continue
            try:
                changed[group] = rebuild(config, values, self.prefixes[group])
            except (TypeError, ValueError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        if self._on_change is not None and changed:
            try:
                self._on_change(changed)
            except (TypeError, ValueError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        self.configs.update(changed)
        return SetParametersResult(successful=True)
