"""Fuzzed specs (issue 13): valid specs mutated (values of every type, huge and tiny numbers,
unicode, missing and extra keys, wrong tables, broken TOML) either validate or raise
``workers.InputError`` with a one-line message, never another exception. Validation only."""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipeline import SweepSpec, parse_spec
from workers import InputError

BASES = [
    {"sweep": {
        "name": "fz", "model": "sdof", "store": "atlas.zarr",
        "axes": {"load": {"start": 0.05, "stop": 0.5, "num": 4},
                 "mesh_frequency": {"start": 0.3, "stop": 2.5, "num": 6}},
        "params": {"mesh_damping": 0.03, "stiffness_harmonics": [0.2, 0.05]},
        "integration": {"steps_per_period": 32, "transient_periods": 50, "sample_periods": 32,
                        "max_period": 8, "lle": True, "period_tolerance": 1e-6},
        "chunks": {"load": 2, "mesh_frequency": 3}}},
    {"sweep": {
        "name": "g6", "model": "gear6dof", "store": "atlas.zarr", "initial": "continuation",
        "axes": {"support_stiffness": {"start": 1e8, "stop": 1e10, "num": 3, "spacing": "log"},
                 "mesh_frequency": {"values": [0.5, 1.0, 1.5]}},
        "params": {"friction": 0.05},
        "chunks": {"support_stiffness": 1}}},
]

text = st.text(st.characters(exclude_categories=("Cs",)), max_size=12)
numbers = st.one_of(
    st.integers(-10, 100), st.integers(-(2**63), 2**63 - 1), st.integers(10**20, 10**40),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 5e-324, 1e-300, 1e300, 1.7976931348623157e308, 0.5, 1.0, 2.0]))
scalars = st.one_of(numbers, text, st.booleans(),
                    st.sampled_from(["sdof", "gear6dof", "log", "linear", "continuation",
                                     "fixed", "load", "mesh_frequency", "", "é", "\u2603"]))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(text, inner, max_size=3)), max_leaves=6)


def _paths(node, prefix=()):
    """Every (path, value) in the nested dict, tables included."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield (*prefix, k), v
            yield from _paths(v, (*prefix, k))


def _set(doc, path, value):
    node = doc
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value


def _delete(doc, path):
    node = doc
    for k in path[:-1]:
        node = node[k]
    del node[path[-1]]


@st.composite
def mutated(draw):
    doc = json.loads(json.dumps(draw(st.sampled_from(BASES))))
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p, _ in _paths(doc)]
        if draw(st.integers(0, 9)):  # mostly inside [sweep], now and then [sweep] itself
            paths = [p for p in paths if len(p) > 1]
        op = draw(st.sampled_from(["replace", "replace", "delete", "add", "rename"]))
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        if op == "replace":
            _set(doc, path, draw(values))
        elif op == "delete":
            _delete(doc, path)
        elif op == "rename":
            node = doc
            for k in path[:-1]:
                node = node[k]
            node[draw(text)] = node.pop(path[-1])
        else:  # add a key to a table
            tables = [()] + [p for p, v in _paths(doc) if isinstance(v, dict)]
            where = draw(st.sampled_from(tables))
            node = doc
            for k in where:
                node = node[k]
            node[draw(st.one_of(text, st.sampled_from(["num", "values", "spacing", "lle",
                                                       "friction", "load", "step"])))] = \
                draw(values)
    body = _toml(doc)
    if draw(st.integers(0, 9)) == 0:  # break the TOML itself now and then
        at = draw(st.integers(0, len(body)))
        body = body[:at] + draw(st.text(max_size=3)) + body[at:]
    return body


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)  # repr: 'inf', '-inf', '1e+300', ...
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return "{ " + ", ".join(f"{json.dumps(k, ensure_ascii=False)} = {_value(x)}"
                            for k, x in v.items()) + " }"


def _toml(doc: dict) -> str:
    return "".join(f"{json.dumps(k, ensure_ascii=False)} = {_value(v)}\n" for k, v in doc.items())


@contextlib.contextmanager
def _in_tmp():
    old = os.getcwd()
    with tempfile.TemporaryDirectory() as d:
        os.chdir(d)
        try:
            yield d
        finally:
            os.chdir(old)


def test_the_unmutated_bases_validate():
    with _in_tmp():
        for base in BASES:
            assert isinstance(parse_spec(_toml(base)), SweepSpec)


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(body=mutated())
def test_mutated_specs_validate_or_raise_one_line_input_error(body):
    with _in_tmp() as d:
        try:
            spec = parse_spec(body)
        except InputError as exc:
            msg = str(exc)
            assert msg and len(msg.splitlines()) == 1, repr(msg)
        else:
            assert isinstance(spec, SweepSpec) and spec.size >= 1
        assert os.listdir(d) == []  # validation writes nothing
