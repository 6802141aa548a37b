"""
Frozen dataclasses as config schemas, ROS 2 parameter YAML files as their values.

One mechanism for every component: a frozen dataclass lists the fields (with defaults and
an attribute docstring each), a ``config/*.yaml`` file in ``/**: ros__parameters:`` form
holds the values, nested by component (``world.area_size_m``), and offline tools and nodes
load the same file into the same dataclass. An unknown key, a value of the wrong type or
out of range is a ``ValueError`` that names the key.
"""

import ast
import dataclasses
import inspect
import math
from pathlib import Path
import textwrap
import typing

import yaml

SHARED_BLOCK = '/**'


class ConfigError(ValueError):
    """A config file or value is malformed; the message names the file and key."""


def field_docs(cls):
    """
    Return ``{field: docstring}`` from the attribute docstrings of a dataclass.

    :param cls: a dataclass whose fields are each followed by a string literal.
    :return: the first line of each field's docstring, '' where there is none.
    """
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body
    docs = {}
    for node, following in zip(body, body[1:]):
        if (isinstance(node, ast.AnnAssign) and isinstance(following, ast.Expr)
                and isinstance(following.value, ast.Constant)
                and isinstance(following.value.value, str)):
            docs[node.target.id] = ' '.join(following.value.value.split())
    return {f.name: docs.get(f.name, '') for f in dataclasses.fields(cls)}


def _coerce(value, kind, key):
    """Return ``value`` as the field type ``kind``, or raise naming ``key``."""
    origin = typing.get_origin(kind)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f'{key}: expected a list, got {value!r}')
        item_kind = typing.get_args(kind)[0]
        return tuple(_coerce(v, item_kind, f'{key}[{i}]') for i, v in enumerate(value))
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f'{key}: expected true or false, got {value!r}')
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f'{key}: expected an integer, got {value!r}')
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f'{key}: expected a number, got {value!r}')
        if not math.isfinite(value):
            raise ConfigError(f'{key}: expected a finite number, got {value!r}')
        return float(value)
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(f'{key}: expected a string, got {value!r}')
        return value
    raise TypeError(f'{key}: unsupported config field type {kind!r}')


def build_config(cls, values, section):
    """
    Build the frozen dataclass ``cls`` from a mapping, strictly.

    :param cls: the config dataclass.
    :param values: mapping of field name to value (missing fields keep their defaults).
    :param section: the key prefix used in error messages, e.g. ``'world'``.
    :return: an instance of ``cls``.
    :raises ConfigError: on an unknown key, a wrong type or an out-of-range value.
    """
    if values is None:
        values = {}
    if not isinstance(values, dict):
        raise ConfigError(f'{section}: expected a mapping of parameters, got {values!r}')
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ConfigError(f'unknown parameter {section}.{unknown[0]} '
                          f'(known: {", ".join(sorted(names))})')
    kwargs = {k: _coerce(v, hints[k], f'{section}.{k}') for k, v in values.items()}
    try:
        return cls(**kwargs)
    except ConfigError as error:
        raise ConfigError(f'{section}.{error}') from None


def node_parameter(parameters, name, default):
    """
    Return the value of a node's own parameter, or ``default`` if it was not given.

    :param parameters: ``Node.get_parameters_by_prefix('')`` (name -> rclpy Parameter).
    """
    parameter = parameters.get(name)
    return default if parameter is None else parameter.value


def sections_from_parameters(parameters, classes, ignore_prefixes=('qos_overrides',)):
    """
    Build config sections from a node's flat ROS parameters (``'world.num_uavs': 5``).

    A node started with ``--params-file`` holds every ``section.key`` of that file as a
    parameter; this checks them as strictly as ``build_config`` does a YAML file.

    :param parameters: ``{dotted name: value}`` (``Node.get_parameters_by_prefix('')``).
    :param classes: ``{section: config dataclass}``.
    :param ignore_prefixes: dotted prefixes that belong to ROS itself.
    :raises ConfigError: for an unknown section or key, a wrong type or a bad value.
    """
    values = {name: {} for name in classes}
    for name, value in parameters.items():
        value = getattr(value, 'value', value)
        section, dot, key = name.partition('.')
        if not dot or section in ignore_prefixes:
            continue
        if section not in classes:
            raise ConfigError(f'unknown parameter section {section!r} in {name!r} '
                              f'(known: {", ".join(classes)})')
        if not isinstance(value, (str, bytes)) and hasattr(value, '__len__'):
            value = list(value)
        values[section][key] = value
    return {name: build_config(cls, values[name], name) for name, cls in classes.items()}


def check(condition, key, message):
    """Raise ``ConfigError('<key>: <message>')`` unless ``condition``; for __post_init__."""
    if not condition:
        raise ConfigError(f'{key}: {message}')


def load_params(path, node_name=None):
    """
    Read a ROS 2 parameter YAML file and return its parameters as a nested dict.

    :param path: the YAML file, with a ``/**:`` block and optional per-node blocks.
    :param node_name: also merge this node's block over the shared one.
    :return: the parameters, nested by component (``{'world': {...}, ...}``).
    :raises ConfigError: if the file is not in ``<node>: ros__parameters:`` form.
    """
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ConfigError(f'{path}: cannot read parameters: {error}') from None
    if document is None:
        return {}
    if not isinstance(document, dict):
        raise ConfigError(f'{path}: expected node blocks like "/**: ros__parameters:"')
    for block, content in document.items():
        if not isinstance(content, dict) or set(content) != {'ros__parameters'}:
            raise ConfigError(f'{path}: block {block!r} must hold only "ros__parameters" '
                              '(expected "/**:" or "<node>:" blocks)')
    merged = {}
    for block in (SHARED_BLOCK, node_name):
        if block is not None and block in document:
            _merge(merged, document[block]['ros__parameters'] or {}, f'{path}: {block}')
    return merged


def _merge(into, update, where):
    if not isinstance(update, dict):
        raise ConfigError(f'{where}: ros__parameters must be a mapping')
    for key, value in update.items():
        if isinstance(value, dict):
            _merge(into.setdefault(key, {}), value, f'{where}.{key}')
        else:
            into[key] = value


def config_to_params(config):
    """Return a config dataclass as a plain dict of YAML-ready values (tuples as lists)."""
    return {k: list(v) if isinstance(v, tuple) else v
            for k, v in dataclasses.asdict(config).items()}


def dump_params(sections, path=None, header=''):
    """
    Write configs as a commented ROS 2 parameter file under ``/**``; return the YAML text.

    Each value is preceded by its field's docstring as a comment, so a resolved config in
    a run folder documents itself.

    :param sections: ``{'world': WorldConfig(...), ...}``.
    :param path: file to write (atomically), or None to only return the text.
    :param header: comment lines to put first (without the leading '# ').
    """
    lines = [f'# {line}'.rstrip() for line in header.splitlines()]
    lines += [f'{SHARED_BLOCK}:', '  ros__parameters:']
    for name, config in sections.items():
        lines.append(f'    {name}:')
        docs = field_docs(type(config))
        for key, value in config_to_params(config).items():
            for doc_line in textwrap.wrap(docs[key], 88):
                lines.append(f'      # {doc_line}')
            rendered = yaml.safe_dump(value, default_flow_style=True, width=1000).strip()
            rendered = rendered.removesuffix('\n...').strip()
            lines.append(f'      {key}: {rendered}')
    text = '\n'.join(lines) + '\n'
    if path is not None:
        path = Path(path)
        tmp = path.with_name(path.name + '.tmp')
        tmp.write_text(text)
        tmp.replace(path)
    return text
