"""Hypothesis strategies that mutate valid seed files, so generated inputs get past the parsers and into
the checks behind them: byte flips, cuts, inserted tokens, lines deleted or repeated, numbers replaced
by extremes, and for YAML and JSON keys deleted and values swapped for other types."""

from __future__ import annotations

import copy
import json
import re
from typing import Any

import yaml
from hypothesis import strategies as st

# numbers a physical file never has: each one is a test of a bound
EXTREME_NUMBERS = (
    "1e300",
    "-1e300",
    "-1",
    "0",
    "-0",
    "nan",
    "inf",
    "-inf",
    "1e9",
    "1e-300",
    "99999999999999999999999999999",
    "-99999999999999999999999999999",
    "0.5",
    "3",
    "65535",
    "0x1F",
    "1_0",
)
# bytes that parsers care about: separators, quotes, YAML syntax, control and invalid UTF-8 bytes
TOKENS = (
    b"\x00",
    b"\xff\xfe",
    b"\x1b[31m",
    b"\x07",
    b"\n",
    b"\r\n",
    b"\r",
    b",",
    b",,",
    b":",
    b": ",
    b"- ",
    b"[",
    b"]",
    b"{",
    b"}",
    b"#",
    b'"',
    b"'",
    b"\t",
    b" ",
    b"&a ",
    b"*a",
    b"!!binary ",
    b"!!python/object/apply:os.system ",
    b"\xe2\x80\xae",  # U+202E, right-to-left override
    b"\xc3",  # a cut UTF-8 sequence
    b"nan",
    b"1e300",
    b"-1",
    b"0",
)
# values a YAML or JSON key may be swapped for: other types, extremes, empty and odd containers
VALUES: tuple[Any, ...] = (
    None,
    True,
    False,
    0,
    -1,
    1,
    10**30,
    -(10**30),
    10**400,
    1e300,
    -1e300,
    1e-300,
    float("nan"),
    float("inf"),
    float("-inf"),
    0.5,
    "",
    "x",
    "I",
    "II",
    "udds",
    "paper",
    "realtime",
    "lockstep",
    "spawn",
    "external",
    "embedded",
    "blf",
    "log",
    "a.csv",
    "\x1b[31m\x00\n",
    "y" * 5000,
    [],
    [1, 2],
    [[[]]],
    {},
    {"x": 1},
    {"signal": "speed_kmh", "gt": 1.0},
    "2002-01-01",
)

FACTORS = (0, 0.5, 0.9, 1.1, 2, 10)

_NUMBER = re.compile(rb"(?<![\w.])-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?(?![\w.])")


def _lines(data: bytes) -> list[bytes]:
    return data.split(b"\n")


@st.composite
def mutated_bytes(draw: st.DrawFn, seed: bytes, max_ops: int = 4, numbers: bool = True) -> bytes:
    """`seed` with 1 to max_ops mutations applied one after another."""
    data = seed
    kinds = ["flip", "cut", "insert", "delete", "del_line", "dup_line", "swap_lines"]
    if numbers:
        kinds += ["number", "number", "number"]  # the deepest checks are behind a number that parses
    for _ in range(draw(st.integers(1, max_ops))):
        kind = draw(st.sampled_from(kinds))
        n = len(data)
        if kind == "flip" and n:
            i = draw(st.integers(0, n - 1))
            data = data[:i] + bytes((data[i] ^ draw(st.integers(1, 255)),)) + data[i + 1 :]
        elif kind == "cut":
            data = data[: draw(st.integers(0, n))]
        elif kind == "insert":
            i = draw(st.integers(0, n))
            data = data[:i] + draw(st.sampled_from(TOKENS)) + data[i:]
        elif kind == "delete" and n:
            i = draw(st.integers(0, n - 1))
            data = data[:i] + data[i + draw(st.integers(1, 64)) :]
        elif kind in ("del_line", "dup_line", "swap_lines"):
            lines = _lines(data)
            i = draw(st.integers(0, len(lines) - 1))
            if kind == "del_line":
                del lines[i]
            elif kind == "dup_line":
                lines.insert(i, lines[i])
            else:
                j = draw(st.integers(0, len(lines) - 1))
                lines[i], lines[j] = lines[j], lines[i]
            data = b"\n".join(lines)
        elif kind == "number":
            found = list(_NUMBER.finditer(data))
            if found:
                m = found[draw(st.integers(0, len(found) - 1))]
                if draw(st.booleans()):
                    number = draw(st.sampled_from(EXTREME_NUMBERS))
                else:  # near the old one: the file still parses and its checks run
                    number = f"{float(m.group()) * draw(st.sampled_from(FACTORS)):g}"
                data = data[: m.start()] + number.encode() + data[m.end() :]
    return data


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Every key path into a parsed YAML/JSON tree (the root too)."""
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, (*prefix, i))
    return out


def _get(node: Any, path: tuple) -> Any:
    for k in path:
        node = node[k]
    return node


@st.composite
def mutated_tree(draw: st.DrawFn, tree: Any, max_ops: int = 3) -> Any:
    """A copy of a parsed YAML/JSON tree with keys deleted, renamed or added and values replaced."""
    tree = json.loads(json.dumps(tree))  # a deep copy (the seeds are plain data)
    for _ in range(draw(st.integers(1, max_ops))):
        paths = _paths(tree)
        path = draw(st.sampled_from(paths))
        kind = draw(st.sampled_from(["replace", "replace", "replace", "scale", "scale", "delete", "rename", "add"]))
        if not path:  # the root
            if kind == "replace":
                tree = copy.deepcopy(draw(st.sampled_from(VALUES)))
            continue
        parent, key = _get(tree, path[:-1]), path[-1]
        value = parent[key]
        if kind == "scale" and isinstance(value, (int, float)) and not isinstance(value, bool):
            # a plausible value, not an absurd one: the run goes on and meets it
            parent[key] = type(value)(value * draw(st.sampled_from(FACTORS)))
        elif kind in ("replace", "scale"):
            parent[key] = copy.deepcopy(draw(st.sampled_from(VALUES)))  # never the shared constant
        elif kind == "delete":
            del parent[key]
        elif kind == "rename" and isinstance(parent, dict):
            parent[f"{key}x"] = parent.pop(key)
        elif kind == "add" and isinstance(parent, dict):
            key = draw(st.sampled_from(["extra", "name", "schedule", "criteria", "faults"]))
            parent[key] = copy.deepcopy(draw(st.sampled_from(VALUES)))
    return tree


def yaml_dump(tree: Any) -> bytes:
    # allow_unicode=False: control characters are written as YAML escapes and come back as they were
    return yaml.safe_dump(tree, sort_keys=False).encode("utf-8")


def mutated_yaml(seed: bytes) -> st.SearchStrategy[bytes]:
    """Structural mutations (they reach the checks behind the parser) and byte-level ones."""
    tree = yaml.safe_load(seed.decode("utf-8"))
    return st.one_of(mutated_tree(tree).map(yaml_dump), mutated_tree(tree).map(yaml_dump), mutated_bytes(seed))


def mutated_json(seed: bytes) -> st.SearchStrategy[bytes]:
    tree = json.loads(seed)
    return st.one_of(mutated_tree(tree).map(lambda t: json.dumps(t).encode()), mutated_bytes(seed))
