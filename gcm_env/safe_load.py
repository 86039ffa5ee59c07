"""Bounded reading of YAML and JSON input files: size, nesting and alias expansion are capped
before anything is built or formatted, so no input can hang a command or exhaust memory.

YAML follows the 1.2 core schema (``5e-1`` is a number, ``1:30`` and ``yes`` are strings, ``017``
is seventeen); duplicate keys are an error. Every error is a one-line ``ValueError`` that starts
with the file's name.
"""

from __future__ import annotations

import json
import os
import re
import stat
from typing import Any

import yaml
from yaml.composer import ComposerError
from yaml.constructor import ConstructorError
from yaml.nodes import MappingNode, ScalarNode, SequenceNode

MAX_BYTES = 8 * 1024 * 1024  # a 1000-obstacle forest is about 120 kB
MAX_DEPTH = 32  # scenario files nest 4 levels, plan files 3
MAX_NODES = 2_000_000  # scalars and collections after expanding every alias

_MERGE_TAG = "tag:yaml.org,2002:merge"


def read_bounded(path: str | os.PathLike, *, limit: int = MAX_BYTES) -> str:
    """The UTF-8 text of the regular file ``path``, refused if larger than ``limit`` bytes.

    Raises:
        ValueError: naming ``path`` when it is missing, unreadable, not a regular file (a device
            such as ``/dev/zero``, a FIFO, a directory), too large, or not UTF-8.
    """
    try:
        with open(path, "rb") as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
                raise ValueError(f"{path}: not a regular file")
            data = f.read(limit + 1)
    except OSError as e:
        raise ValueError(f"{path}: cannot read: {e.strerror or e}") from None
    if len(data) > limit:
        raise ValueError(f"{path}: larger than {limit} bytes; refused")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ValueError(f"{path}: not UTF-8 text (invalid byte at offset {e.start})") from None


# ----------------------------------------------------------------------------- YAML


class _Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 core scalars, duplicate-key errors and a nesting cap."""

    yaml_implicit_resolvers: dict = {}

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise ComposerError(None, None, f"nested deeper than {MAX_DEPTH} levels", mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: Any, deep: bool = False) -> dict:
        if isinstance(node, MappingNode):
            seen = set()
            for key_node, _ in node.value:
                if key_node.tag == _MERGE_TAG:
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                except TypeError:  # unhashable: the base class reports it
                    continue
                if duplicate:
                    raise ConstructorError(
                        None, None, f"duplicate key {_short(key)}", key_node.start_mark
                    )
                seen.add(key)
        return super().construct_mapping(node, deep)


def _construct_int(loader: _Loader, node: ScalarNode) -> int | float:
    text = loader.construct_scalar(node)
    if text.startswith("0o"):
        return int(text[2:], 8)
    if text.startswith("0x"):
        return int(text[2:], 16)
    if len(text) > 25:  # beyond any float's precision; float() gives inf past 1e308
        return float(text)
    return int(text, 10)


for _tag, _pattern, _first in (
    ("bool", r"true|True|TRUE|false|False|FALSE", "tTfF"),
    ("int", r"[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+", "-+0123456789"),
    (
        "float",
        r"[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
        r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN)",
        "-+.0123456789",
    ),
    ("null", r"~|null|Null|NULL|", ["~", "n", "N", ""]),
    ("merge", r"<<", "<"),
):
    _Loader.add_implicit_resolver(
        f"tag:yaml.org,2002:{_tag}", re.compile(f"^(?:{_pattern})$"), list(_first)
    )
_Loader.add_constructor("tag:yaml.org,2002:int", _construct_int)


def _expanded_size(node: Any, memo: dict[int, int | None]) -> int:
    """Nodes in ``node`` with every alias expanded (memoised, so linear in the file)."""
    key = id(node)
    if key in memo:
        size = memo[key]
        if size is None:
            raise ValueError("a recursive alias (an anchor used inside itself)")
        return size
    memo[key] = None
    if isinstance(node, SequenceNode):
        size = 1 + sum(_expanded_size(c, memo) for c in node.value)
    elif isinstance(node, MappingNode):
        size = 1 + sum(_expanded_size(k, memo) + _expanded_size(v, memo) for k, v in node.value)
    else:
        size = 1
    if size > MAX_NODES:
        raise ValueError(f"more than {MAX_NODES} values once aliases are expanded")
    memo[key] = size
    return size


def _yaml_message(e: yaml.YAMLError) -> str:
    if isinstance(e, yaml.MarkedYAMLError) and e.problem_mark is not None:
        what = "; ".join(x for x in (e.context, e.problem) if x)
        return f"line {e.problem_mark.line + 1}, column {e.problem_mark.column + 1}: {what}"
    return " ".join(str(e).split())


def parse_yaml(text: str, source: str) -> Any:
    """Parse one YAML document, bounded; ``None`` for an empty one.

    Raises:
        ValueError: ``"SOURCE: not valid YAML: line L, column C: problem"`` and the like.
    """
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _expanded_size(node, {})
        return loader.construct_document(node)
    except yaml.YAMLError as e:
        raise ValueError(f"{source}: not valid YAML: {_yaml_message(e)}") from None
    except (ValueError, RecursionError) as e:
        raise ValueError(f"{source}: refused: {e}") from None
    finally:
        loader.dispose()


def load_yaml(path: str | os.PathLike) -> Any:
    """:func:`read_bounded` then :func:`parse_yaml`."""
    return parse_yaml(read_bounded(path), str(path))


# ----------------------------------------------------------------------------- JSON


def _json_depth(text: str) -> int:
    """The deepest bracket nesting of JSON ``text`` (strings skipped), in one linear scan."""
    depth = deepest = 0
    for m in re.finditer(r'"(?:[^"\\]|\\.)*"|[\[\]{}]', text):
        c = m.group()
        if c in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif c in "]}":
            depth -= 1
    return deepest


def _reject_constant(name: str) -> None:
    raise ValueError(f"{name} is not a JSON number")


def parse_json(text: str, source: str) -> Any:
    """Parse JSON text, refusing nesting beyond ``MAX_DEPTH`` and NaN / Infinity.

    Raises:
        ValueError: ``"SOURCE: not valid JSON: ..."`` on one line.
    """
    if _json_depth(text) > MAX_DEPTH:
        raise ValueError(f"{source}: refused: nested deeper than {MAX_DEPTH} levels")
    try:
        return json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as e:
        msg = f"line {e.lineno}, column {e.colno}: {e.msg}"
        raise ValueError(f"{source}: not valid JSON: {msg}") from None
    except (ValueError, RecursionError) as e:
        raise ValueError(f"{source}: not valid JSON: {e}") from None


def load_json(path: str | os.PathLike) -> Any:
    """:func:`read_bounded` then :func:`parse_json`."""
    return parse_json(read_bounded(path), str(path))


def _short(v: Any, width: int = 60) -> str:
    s = repr(v) if isinstance(v, (str, int, float, bool)) or v is None else type(v).__name__
    return s if len(s) <= width else s[: width - 3] + "..."
