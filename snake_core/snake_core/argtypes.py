"""argparse `type=` checkers for the ``snake`` subcommands: a bad value is the parser's clear error, never a traceback."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from snake_core.config._load import clip

MAX_COUNT = 1_000_000  # trials, jobs: far past anything a machine runs, far below what overflows
MAX_SEED = 2**32 - 1  # numpy's SeedSequence takes any int, but seeds name trial folders: keep them short


def _shown(text: str) -> str:
    return repr(clip(text, 80))


def _integer(text: str) -> int:
    try:
        # int() refuses more than 4300 digits itself; a length check keeps that cheap and the message ours
        if len(text) > 30:
            raise ValueError
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{_shown(text)} is not an integer") from None


def int_range(lo: int, hi: int) -> Callable[[str], int]:
    """An integer in [lo, hi]."""

    def check(text: str) -> int:
        value = _integer(text)
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{value} is not between {lo} and {hi}")
        return value

    check.__name__ = "integer"
    return check


positive_int = int_range(1, MAX_COUNT)
seed = int_range(0, MAX_SEED)


def duration(text: str) -> float:
    """A finite, non-negative number of seconds (0: the config's own value)."""
    try:
        if len(text) > 40:
            raise ValueError
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{_shown(text)} is not a number of seconds") from None
    if not math.isfinite(value) or value < 0.0 or value > 86_400.0:
        raise argparse.ArgumentTypeError(f"{_shown(text)} is not between 0 and 86400 s")
    return value


def _path(text: str) -> Path:
    if not text or "\x00" in text:
        raise argparse.ArgumentTypeError(f"{_shown(text)} is not a path")
    return Path(text)


def out_dir(text: str) -> Path:
    """A folder to write into: absent (it is created) or a directory, never a file."""
    path = _path(text)
    try:
        if path.exists() and not path.is_dir():
            raise argparse.ArgumentTypeError(f"{_shown(text)} is a file, not a folder")
        for parent in path.parents:
            if parent.exists():
                if not parent.is_dir():
                    raise argparse.ArgumentTypeError(f"{_shown(text)}: {_shown(str(parent))} is a file, not a folder")
                break
    except OSError as exc:  # a name too long, a permission denied on the way
        raise argparse.ArgumentTypeError(f"{_shown(text)}: {exc.strerror}") from None
    return path


def _existing(text: str, test: Callable[[Path], bool], what: str) -> Path:
    path = _path(text)
    try:
        ok = test(path)
    except OSError as exc:
        raise argparse.ArgumentTypeError(f"{_shown(text)}: {exc.strerror}") from None
    if not ok:
        raise argparse.ArgumentTypeError(f"{_shown(text)} {what}")
    return path


def existing_dir(text: str) -> Path:
    """A directory that exists."""
    return _existing(text, Path.is_dir, "is not a directory")


def existing_path(text: str) -> Path:
    """A file or directory that exists."""
    return _existing(text, Path.exists, "does not exist")


MAX_NAME = 100


def name(text: str) -> str:
    """A name (controller, case, section): 1 to 100 printable characters."""
    if not 0 < len(text) <= MAX_NAME or not text.isprintable():
        raise argparse.ArgumentTypeError(f"{_shown(text)} is not a name (1 to {MAX_NAME} printable characters)")
    return text


class NameList(argparse.Action):
    """``--opt a,b c`` and ``--opt a --opt b``: names comma- or space-separated, gathered into one flat list.

    Use with ``nargs="+"`` and ``type=names``; a repeated option adds to the list rather than replacing it.
    """

    def __call__(
        self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any, option: str | None = None
    ) -> None:
        seen = getattr(namespace, self.dest, None)
        flat = list(seen) if isinstance(seen, list) and seen is not self.default else []
        for group in values:
            flat += [n for n in (group if isinstance(group, list) else [group]) if n not in flat]
        setattr(namespace, self.dest, flat)


def names(text: str) -> list[str]:
    """A comma-separated list of names, at least one and at most 100."""
    found = [name(n.strip()) for n in text.split(",", MAX_NAME) if n.strip()]
    if not found or len(found) > MAX_NAME:
        raise argparse.ArgumentTypeError(f"{_shown(text)} names nothing" if not found else "more than 100 names")
    return found
