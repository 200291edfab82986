"""Strict, bounded YAML reading: UTF-8 only, no duplicate keys, bounded size, depth and alias expansion."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from snake_core.config._load import ConfigError, clip

Node = Any  # yaml.Node: PyYAML ships no type information
MappingNode, ScalarNode, SequenceNode = yaml.MappingNode, yaml.ScalarNode, yaml.SequenceNode

MAX_BYTES = 128 * 1024  # the shipped config is ~11 kB in all; bounds the parse to well under a second
MAX_DEPTH = 40  # the deepest shipped value is 5 levels down
MAX_VALUES = 200_000  # values after every alias is expanded (the shipped config has ~2,000)


class _TooDeepError(Exception):
    """Composition went past MAX_DEPTH (raised before Python's own recursion limit, which is slow to hit)."""

    def __init__(self, where: str) -> None:
        super().__init__(where)
        self.where = where


class _Loader(yaml.SafeLoader):  # type: ignore[misc]
    """SafeLoader whose composer stops at MAX_DEPTH; the composed graph is checked before construction."""

    _depth = 0

    def fetch_flow_collection_start(self, token_class: Any) -> None:
        # the scanner's simple-key bookkeeping is quadratic in flow depth: stop before it matters
        if self.flow_level >= MAX_DEPTH:
            mark = self.get_mark()
            raise _TooDeepError(f"line {mark.line + 1}, column {mark.column + 1}")
        super().fetch_flow_collection_start(token_class)  # type: ignore[misc]

    def compose_node(self, parent: Node | None, index: object) -> Node | None:
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise _TooDeepError(f"line {mark.line + 1}, column {mark.column + 1}")
            return super().compose_node(parent, index)  # type: ignore[no-any-return]
        finally:
            self._depth -= 1


def _where(node: Node) -> str:
    mark = node.start_mark
    return f"line {mark.line + 1}, column {mark.column + 1}"


def _key_text(node: Node) -> str:
    return clip(str(node.value), 60) if isinstance(node, ScalarNode) else f"a {node.id} key"


def _check(root: Node, file: str) -> None:
    """Refuse duplicate keys, nesting beyond MAX_DEPTH and documents whose aliases expand past MAX_VALUES.

    Work is linear in the number of distinct nodes: an aliased node's expanded size is computed once.
    """
    sizes: dict[int, int] = {}
    active: set[int] = set()
    # iterative post-order walk: (node, depth, children pushed?)
    stack: list[tuple[Node, int, bool]] = [(root, 1, False)]
    while stack:
        node, depth, expanded = stack.pop()
        ident = id(node)
        if depth > MAX_DEPTH:
            raise ConfigError(
                file, "(structure)", f"nesting deeper than {MAX_DEPTH} at {_where(node)}", "a flatter file"
            )
        if isinstance(node, ScalarNode):
            sizes[ident] = 1
            continue
        children: list[Node]
        if isinstance(node, MappingNode):
            children = [n for pair in node.value for n in pair]
        elif isinstance(node, SequenceNode):
            children = list(node.value)
        else:  # pragma: no cover - the composer makes only these three kinds
            children = []
        if expanded:
            active.discard(ident)
            sizes[ident] = 1 + sum(sizes[id(c)] for c in children)
            if sizes[ident] > MAX_VALUES:
                raise ConfigError(
                    file,
                    "(structure)",
                    f"more than {MAX_VALUES} values once its aliases are expanded (at {_where(node)})",
                    "a config without alias bombs",
                )
            continue
        if ident in sizes:
            continue
        if ident in active:
            raise ConfigError(
                file, "(structure)", f"an alias that contains itself at {_where(node)}", "no recursive aliases"
            )
        active.add(ident)
        if isinstance(node, MappingNode):
            _check_keys(node, file)
        stack.append((node, depth, True))
        stack.extend((c, depth + 1, False) for c in children if id(c) not in sizes)


def _check_keys(node: Node, file: str) -> None:
    seen: dict[tuple[str, str], Node] = {}
    for key, _ in node.value:
        if not isinstance(key, ScalarNode) or key.tag == "tag:yaml.org,2002:merge":
            continue
        ident = (key.tag, str(key.value))
        if ident in seen:
            raise ConfigError(
                file,
                _key_text(key),
                f"a duplicate key at {_where(key)} (first at {_where(seen[ident])})",
                "each key once in a mapping",
            )
        seen[ident] = key


# libyaml (bundled with PyYAML's wheels) parses ~20x faster than the pure-Python parser.
_CLoader: type[Any] | None = getattr(yaml, "CSafeLoader", None)
_OPEN = (yaml.SequenceStartEvent, yaml.MappingStartEvent)
_CLOSE = (yaml.SequenceEndEvent, yaml.MappingEndEvent)


def _depth_check(text: str, loader_cls: type[Any]) -> None:
    depth = 0
    for event in yaml.parse(text, Loader=loader_cls):
        if isinstance(event, _OPEN):
            depth += 1
            if depth > MAX_DEPTH:
                mark = event.start_mark
                raise _TooDeepError(f"line {mark.line + 1}, column {mark.column + 1}")
        elif isinstance(event, _CLOSE):
            depth -= 1


def parse_yaml(text: str, file: str) -> Any:
    """The one document in text, checked; ConfigError naming file for anything malformed or hostile."""
    if len(text) > MAX_BYTES:
        raise ConfigError(file, "(file)", f"more than {MAX_BYTES} characters", "a config file of at most 128 KiB")
    loader_cls = _CLoader or _Loader
    loader = loader_cls(text)
    try:
        _depth_check(text, loader_cls)
        node = loader.get_single_node()
        if node is None:
            return None
        _check(node, file)
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "somewhere"
        problem = clip(str(getattr(exc, "problem", "") or ""), 100)
        raise ConfigError(
            file, "(syntax)", f"invalid YAML at {where}" + (f" ({problem})" if problem else ""), "well-formed YAML"
        ) from exc
    except (ValueError, OverflowError) as exc:  # an int past Python's 4300-digit limit, a bad timestamp
        raise ConfigError(
            file, "(syntax)", f"a value YAML cannot convert ({clip(str(exc), 100)})", "ordinary numbers and strings"
        ) from exc
    except _TooDeepError as exc:
        raise ConfigError(
            file, "(structure)", f"nesting deeper than {MAX_DEPTH} at {exc.where}", "a flatter file"
        ) from exc
    except RecursionError as exc:
        raise ConfigError(file, "(structure)", "nesting too deep to read", "a flatter file") from exc
    finally:
        loader.dispose()


def read_text(path: Path) -> str:
    """path's text: UTF-8, at most MAX_BYTES; ConfigError otherwise."""
    try:
        with path.open("rb") as f:
            data = f.read(MAX_BYTES + 1)
    except OSError as exc:
        raise ConfigError(str(path), "(file)", f"unreadable ({exc.strerror or exc})", "a readable YAML file") from exc
    if len(data) > MAX_BYTES:
        raise ConfigError(str(path), "(file)", f"more than {MAX_BYTES} bytes", "a config file of at most 128 KiB")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            str(path), "(file)", f"bytes that are not UTF-8 (first at byte {exc.start})", "a UTF-8 text file"
        ) from exc


def load_yaml_file(path: Path) -> Any:
    """Read and parse one YAML file strictly."""
    return parse_yaml(read_text(path), str(path))
