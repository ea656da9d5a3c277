"""The sweep spec: a TOML file (or the same as a Python object) that names everything a sweep needs.

A spec is validated completely when it is built: every bad field raises one
:class:`workers.InputError` (one line, naming the field, showing the value, stating the rule and
suggesting the fix) before anything is written or submitted.

docs/spec.md lists every key with its default and rule. The TOML form (the first axis is the
first dimension of the atlas)::

    [sweep]
    name = "demo"
    model = "gear6dof"
    store = "atlas.zarr"          # relative to the working directory; --store overrides it
    initial = "fixed"             # or "continuation" (along mesh_frequency)

    [sweep.axes]
    support_stiffness = { start = 1e8, stop = 1e10, num = 16, spacing = "log" }
    mesh_frequency = { start = 0.3, stop = 2.5, num = 64 }      # or { values = [...] }

    [sweep.params]                # fixed overrides of the model defaults
    friction = 0.05

    [sweep.integration]           # workers.Integration and workers.Thresholds fields
    steps_per_period = 256

    [sweep.chunks]                # points per chunk along each axis
    support_stiffness = 4
    mesh_frequency = 16
"""

from __future__ import annotations

import hashlib
import json
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from workers import (
    PARAMETERS,
    SETTING_NAMES,
    InputError,
    Integration,
    ResolvedParameters,
    Thresholds,
    canonical_settings,
    parameter_names,
    resolve_parameters,
    with_overrides,
)

from ._axis import AXIS_KEYS, MAX_AXIS_POINTS, Axis
from ._settings_text import settings_from_text
from ._toml import check_keys, emit_toml_value

__all__ = ["Axis", "SweepSpec", "load_spec", "parse_spec", "DEFAULT_CHUNK", "INITIAL_POLICIES",
           "SWEEP_KEYS", "AXIS_KEYS", "MAX_AXIS_POINTS", "MAX_GRID_POINTS", "MAX_CHUNKS",
           "MAX_STORE_BYTES"]

#: Default points per chunk along an axis (the whole axis when it is shorter).
DEFAULT_CHUNK = 16
#: Initial-state policies: every point from the model's x0/v0, or frequency continuation.
INITIAL_POLICIES = ("fixed", "continuation")
#: Directions of a continuation sweep: up (increasing values of the continued axis), down, or
#: both (every row swept up and down, stored along a ``direction`` dimension).
DIRECTION_CHOICES = ("up", "down", "both")
#: The default axis along which ``initial = "continuation"`` carries the final state to the
#: next point (``continuation_axis`` names another).
CONTINUATION_AXIS = "mesh_frequency"

#: The keys of the ``[sweep]`` table: key -> (default, rule and meaning); docs/spec.md is
#: generated from this (``python docs/generate.py``).
SWEEP_KEYS: dict[str, tuple[str, str]] = {
    "name": ("required", "sweep name, the group in the store: a letter, then letters, digits, "
             "'_' or '-', at most 64 characters"),
    "model": ('"gear6dof"', "the model: 'gear6dof' or 'sdof'"),
    "store": ('"atlas.zarr"', "the zarr store directory, relative to the working directory; "
              "`gearatlas submit --store` overrides it"),
    "initial": ('"fixed"', "'fixed': every point starts from the model's x0, v0; "
                "'continuation': along mesh_frequency each point starts from its predecessor's "
                "final state (mesh_frequency must be an axis)"),
    "direction": ("none (up)", "with initial = 'continuation': 'up' (increasing values of the "
                  "continued axis), 'down', or 'both' (each row swept up and down, stored along "
                  "a `direction` dimension, with the `coexistence` flag); given, the sweep also "
                  "stores the `jump` flags (thresholds jump_threshold, coexistence_tolerance)"),
    "continuation_axis": ('"mesh_frequency"', "with initial = 'continuation': the axis along "
                          "which each point starts from its predecessor's final state"),
    "axes": ("required", "table [sweep.axes]: exactly two numeric parameters of the model; the "
             "first is the first dimension"),
    "params": ("{}", "table [sweep.params]: fixed overrides of the model's default parameters; "
               "a parameter may not be both fixed and swept"),
    "integration": ("{}", "table [sweep.integration]: any field of workers.Integration or "
                    "workers.Thresholds"),
    "chunks": ("16 points per axis", "table [sweep.chunks]: points per chunk along each axis, "
               "1 .. the axis length; default min(axis length, 16), and the whole axis along "
               "mesh_frequency with initial = 'continuation' (which requires it)"),
}
_SWEEP_KEYS = tuple(SWEEP_KEYS)
_SPEC_FORMAT = 1  # bump when the canonical content below changes meaning
# Validate every grid combination (e.g. a contact ratio set by two swept geometry parameters)
# up to this many points; beyond it, each axis value against the other axis' ends.
_FULL_CHECK_POINTS = 65536

#: Size limits of one sweep, checked before any axis array is built or anything is written
#: (an axis' own, MAX_AXIS_POINTS, is in pipeline._axis).
#: Grid points of one sweep: 1e8 (a 1e4 x 1e4 grid; ~330 core-hours at the default settings).
MAX_GRID_POINTS = 100_000_000
#: Pipeline chunks (= zarr chunks per variable, one file each, and one dask task each).
MAX_CHUNKS = 1_000_000
#: Raw (uncompressed) bytes the sweep's arrays would hold: 1 TiB (zstd stores about 60 % of it).
MAX_STORE_BYTES = 2**40


def _sweep_settings(integration: Any, thresholds: Any) -> tuple[Integration, Thresholds]:
    """Integration and Thresholds from dataclasses or one mixed dict of their fields."""
    values: dict[str, Any] = {}
    for where, obj, cls in (("integration", integration, Integration),
                            ("thresholds", thresholds, Thresholds)):
        if obj is None:
            continue
        if isinstance(obj, cls):
            obj = obj.as_dict()
        if not isinstance(obj, Mapping):
            raise InputError(f"{where}={obj!r} is not a table of settings; give "
                             f"[sweep.integration] entries or a workers.{cls.__name__}")
        values.update(obj)
    known = set(SETTING_NAMES["integration"]) | set(SETTING_NAMES["thresholds"])
    for name in values:
        if name not in known:
            raise InputError(f"[sweep.integration]: unknown setting {name!r}; model parameters "
                             "go in [sweep.params], settings are the fields of "
                             "workers.Integration and workers.Thresholds")
    _, integ, thr = settings_from_text(values)
    return integ, thr


#: ``SweepSpec(params=...)`` left out: no fixed overrides.
_NO_PARAMS: Mapping[str, Any] = MappingProxyType({})


@dataclass(frozen=True, init=False)
class SweepSpec:
    """A complete, validated sweep: model, two axes, fixed parameters, settings, chunking, store.

    What it is given is converted and checked once, when it is built (by ``_typed_fields``);
    its fields then hold typed values only (see Attributes).

    Parameters
    ----------
    name : str
        Sweep name: a letter then letters, digits, ``_`` or ``-`` (at most 64). It names the
        group in the store.
    axes : mapping or sequence
        Exactly two axes, first = first dimension: a mapping ``parameter -> table`` (tables as
        in TOML: ``{start, stop, num, spacing}`` or ``{values}``, or a list of values), or a
        sequence of :class:`Axis`.
    model : {'gear6dof', 'sdof'}
    params : mapping, optional
        Fixed overrides of the model defaults (not swept).
    integration : workers.Integration or mapping, optional
        A mapping may mix Integration and Thresholds fields (as ``[sweep.integration]`` does).
    thresholds : workers.Thresholds or mapping, optional
    chunks : mapping or (int, int), optional
        Points per chunk along each axis; default ``min(len(axis), 16)``, and the whole axis along
        ``mesh_frequency`` under continuation.
    initial : {'fixed', 'continuation'}
        'fixed': every point starts from the model's x0/v0. 'continuation': along
        ``mesh_frequency`` each point starts from its predecessor's final state, so each chunk
        holds whole frequency rows.
    store : path
        The zarr store (a directory), made absolute against the current working directory.
    text : str, optional
        The spec's TOML text (stored with the sweep); generated when not given.

    Attributes
    ----------
    name, model, initial, direction, continuation_axis, text
        As given (``text`` generated when not given).
    axes : (Axis, Axis)
    params : dict
        The given fixed overrides, resolved.
    integration : workers.Integration
    thresholds : workers.Thresholds
    chunks : (int, int)
    store : str
        The absolute store path.
    resolved_params : workers.ResolvedParameters
        The complete fixed parameter set (defaults updated by ``params``), swept ones excluded:
        resolved here, once; the store and the workers take it as it is.
    fingerprint : str
        SHA-256 of the canonical spec content (everything that affects stored values or layout;
        not the store path, not the text's formatting).
    """

    name: str
    axes: tuple[Axis, Axis]
    model: str
    params: dict[str, Any]  # the given fixed overrides, resolved
    integration: Integration
    thresholds: Thresholds
    chunks: tuple[int, int]
    initial: str
    store: str  # absolute
    text: str = field(compare=False, repr=False)
    direction: str | None
    continuation_axis: str | None
    resolved_params: ResolvedParameters = field(init=False, compare=False, repr=False)
    fingerprint: str = field(init=False, compare=False, repr=False)

    def __init__(self, name: str, axes: Any, model: str = "gear6dof",
                 params: Mapping[str, Any] = _NO_PARAMS, integration: Any = None,
                 thresholds: Any = None, chunks: Any = None, initial: str = "fixed",
                 store: Any = "atlas.zarr", text: str | None = None,
                 direction: str | None = None, continuation_axis: str | None = None):
        typed = _typed_fields(name, axes, model, params, integration, thresholds, chunks,
                              initial, store, direction, continuation_axis)
        for key, value in typed.items():
            object.__setattr__(self, key, value)
        object.__setattr__(self, "text", self.to_toml() if text is None else text)
        object.__setattr__(self, "fingerprint",
                           hashlib.sha256(self.canonical().encode()).hexdigest())

    def __hash__(self) -> int:
        return hash(self.fingerprint)

    # -- derived --------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """Grid shape (len(axis 0), len(axis 1))."""
        return len(self.axes[0]), len(self.axes[1])

    @property
    def size(self) -> int:
        """Number of grid points."""
        return self.shape[0] * self.shape[1]

    @property
    def axis_names(self) -> tuple[str, str]:
        return self.axes[0].name, self.axes[1].name

    @property
    def continuation(self) -> bool:
        return self.initial == "continuation"

    @property
    def continued_axis(self) -> str | None:
        """Name of the axis continued along (``None`` for fixed initial states)."""
        if not self.continuation:
            return None
        return self.continuation_axis or CONTINUATION_AXIS

    @property
    def continue_along(self) -> int | None:
        """Grid axis index of the continuation (``None`` for fixed initial states)."""
        return self.axis_names.index(self.continued_axis) if self.continuation else None

    @property
    def directions(self) -> tuple[str, ...]:
        """The sweep directions computed: () without ``direction`` (a plain continuation, or
        fixed initial states), ('up',), ('down',) or ('up', 'down')."""
        if self.direction is None:
            return ()
        return ("up", "down") if self.direction == "both" else (self.direction,)

    @property
    def chunk_grid(self) -> tuple[int, int]:
        """Number of chunks along each axis (:func:`catalogs.chunk_grid`)."""
        from catalogs import chunk_grid

        return chunk_grid(self.shape, self.chunks)

    def canonical(self) -> str:
        """The canonical content hashed into :attr:`fingerprint` (JSON, sorted keys)."""
        content = {
            "format": _SPEC_FORMAT,
            "name": self.name,
            "model": self.model,
            "axes": [[a.name, a.spacing, [repr(v) for v in a.values]] for a in self.axes],
            "params": self.resolved_params,
            **canonical_settings(self.integration, self.thresholds,
                                 hysteresis=self.direction is not None),
            "chunks": list(self.chunks),
            "initial": self.initial,
        }
        # keys added later enter only when given, so older specs keep their fingerprint
        for key in ("direction", "continuation_axis"):
            if getattr(self, key) is not None:
                content[key] = getattr(self, key)
        return json.dumps(content, sort_keys=True, default=repr)

    def with_store(self, store: Any) -> SweepSpec:
        """The same spec writing to another store."""
        return _replace(self, store=store)

    def to_toml(self) -> str:
        """TOML text that :func:`parse_spec` turns back into an equal spec."""
        lines = ["[sweep]", f"name = {emit_toml_value(self.name)}",
                 f"model = {emit_toml_value(self.model)}",
                 f"store = {emit_toml_value(str(self.store))}",
                 f"initial = {emit_toml_value(self.initial)}"]
        for key in ("direction", "continuation_axis"):
            if getattr(self, key) is not None:
                lines.append(f"{key} = {emit_toml_value(getattr(self, key))}")
        lines += ["", "[sweep.axes]"]
        for ax in self.axes:
            lines.append(f"{ax.name} = {{ values = {emit_toml_value(list(ax.values))}, "
                         f"spacing = {emit_toml_value(ax.spacing)} }}")
        if self.params:
            lines += ["", "[sweep.params]"]
            lines += [f"{k} = {emit_toml_value(v)}" for k, v in self.params.items()]
        lines += ["", "[sweep.integration]"]
        lines += [f"{k} = {emit_toml_value(v)}" for k, v in self.integration.as_dict().items()]
        lines += [f"{k} = {emit_toml_value(v)}" for k, v in self.thresholds.as_dict().items()]
        lines += ["", "[sweep.chunks]"]
        lines += [f"{a.name} = {c}" for a, c in zip(self.axes, self.chunks, strict=True)]
        return "\n".join(lines) + "\n"


def _typed_fields(name: Any, axes: Any, model: Any, params: Any, integration: Any,
                  thresholds: Any, chunks: Any, initial: Any, store: Any, direction: Any,
                  continuation_axis: Any) -> dict[str, Any]:
    """The fields of a :class:`SweepSpec` from what it is given (TOML tables, mappings or typed
    values): every conversion and every rule of a spec, once, in the order its errors are
    reported; ``text`` and ``fingerprint`` are derived from these afterwards."""
    from catalogs import check_new_name  # the one rule, shared with the store

    check_new_name(name)
    if not isinstance(model, str) or model not in _models():
        raise InputError(f"model={model!r} is not a model; use one of "
                         f"{', '.join(_models())}")
    names = parameter_names(model)
    if initial not in INITIAL_POLICIES:
        raise InputError(f"initial={initial!r} is not an initial-state policy; use "
                         f"{' or '.join(repr(p) for p in INITIAL_POLICIES)}")
    # fixed parameters
    if not isinstance(params, Mapping):
        raise InputError(f"params={params!r} is not a table of parameter values")
    given = dict(params)
    resolved = resolve_parameters(model, given)
    # axes
    axes = _build_axes(axes)
    seen = set()
    for ax in axes:
        if ax.name not in PARAMETERS:
            raise InputError(f"[sweep.axes]: unknown parameter {ax.name!r}; the parameters "
                             f"of model {model!r} are: {', '.join(names)}")
        if ax.name not in names:
            raise InputError(f"[sweep.axes]: parameter {ax.name!r} does not belong to model "
                             f"{model!r}; its parameters are: {', '.join(names)}")
        kind = PARAMETERS[ax.name].kind
        if kind not in ("float", "int"):
            raise InputError(f"[sweep.axes]: parameter {ax.name!r} is a {kind} parameter "
                             "and cannot be swept; sweep a numeric parameter")
        if ax.name in seen:
            raise InputError(f"[sweep.axes]: parameter {ax.name!r} is swept twice; sweep two "
                             "different parameters")
        seen.add(ax.name)
        if ax.name in given:
            raise InputError(f"parameter {ax.name!r} is both fixed in [sweep.params] "
                             f"({given[ax.name]!r}) and swept in [sweep.axes]; remove one")
    n0, n1 = len(axes[0]), len(axes[1])
    if n0 * n1 > MAX_GRID_POINTS:
        raise InputError(f"[sweep.axes]: the grid {axes[0].name} x {axes[1].name} = {n0} x "
                         f"{n1} = {n0 * n1:.3g} points is more than the limit of "
                         f"{MAX_GRID_POINTS:.0e} points per sweep; use fewer points or "
                         "split it into several sweeps")
    # settings
    integ, thr = _sweep_settings(integration, thresholds)
    # continuation
    cont = initial == "continuation"
    for key in ("direction", "continuation_axis"):
        value = {'direction': direction, 'continuation_axis': continuation_axis}[key]
        if value is not None and not cont:
            raise InputError(f"{key}={value!r} applies only to initial = 'continuation' "
                             f"(this spec has initial = {initial!r}); remove {key} "
                             "or set initial = 'continuation'")
    if direction is not None and direction not in DIRECTION_CHOICES:
        raise InputError(f"direction={direction!r} is not a sweep direction; use "
                         f"{', '.join(repr(d) for d in DIRECTION_CHOICES)}")
    along = continuation_axis or CONTINUATION_AXIS
    if cont and along not in seen:
        raise InputError(f"initial='continuation' continues along {along!r}, which is not "
                         f"an axis (axes: {axes[0].name}, {axes[1].name}); set "
                         "continuation_axis to one of them or use initial = 'fixed'")
    chunks = _build_chunks(chunks, axes, along if cont else None)
    _check_size(model, axes, chunks, integ, direction)  # cheap: before the value checks
    _check_values(axes, resolved)  # (seconds for 1e5-point axes)
    # the store path's rule, shared with catalogs.create_sweep (imported here: it needs zarr,
    # which a spec refused before this point does not)
    from catalogs import check_store_path

    return dict(name=name, axes=axes, model=model, params={k: resolved[k] for k in given},
                integration=integ, thresholds=thr, chunks=chunks, initial=initial,
                store=check_store_path(store), direction=direction,
                continuation_axis=continuation_axis,
                resolved_params=resolved.without(a.name for a in axes))


def _build_axes(axes: Any) -> tuple[Axis, Axis]:
    if isinstance(axes, Mapping):
        for k in axes:
            if not isinstance(k, str) or not k.isidentifier():
                raise InputError(f"[sweep.axes]: {k!r} is not a parameter name; name two "
                                 "parameters, e.g. support_stiffness and mesh_frequency")
        built = [Axis.from_table(k, v) for k, v in axes.items()]
    elif isinstance(axes, (list, tuple)) and all(isinstance(a, Axis) for a in axes):
        built = list(axes)
    else:
        raise InputError(f"axes={axes!r} is not a table of two axes; write [sweep.axes] with "
                         "two parameters")
    if len(built) != 2:
        raise InputError(f"[sweep.axes] has {len(built)} axes "
                         f"({', '.join(a.name for a in built) or 'none'}); a sweep needs "
                         "exactly two, e.g. support_stiffness and mesh_frequency")
    return built[0], built[1]

def _check_values(axes: tuple[Axis, Axis], resolved: ResolvedParameters) -> None:
    """Every grid point's parameter set must resolve (values through the model's rules).

    All points are checked up to ``_FULL_CHECK_POINTS``; beyond, every value of each axis
    against both end values of the other. A failure that the value causes on its own is
    reported as that axis value's error, otherwise as the point's.
    """
    a, b = axes

    def error(overrides: dict) -> str | None:
        try:
            with_overrides(resolved, overrides)
        except InputError as exc:
            return str(exc)
        return None

    if len(a) * len(b) <= _FULL_CHECK_POINTS:
        pairs = ((x, y) for x in a.values for y in b.values)
    else:
        def ends(ax):
            return sorted({ax.values[0], ax.values[-1]})
        pairs = [(x, y) for x in a.values for y in ends(b)]
        pairs += [(x, y) for x in ends(a) for y in b.values]
    for x, y in pairs:
        msg = error({a.name: x, b.name: y})
        if msg is None:
            continue
        for ax, v in ((a, x), (b, y)):
            if error({ax.name: v}) == msg:
                raise InputError(f"[sweep.axes] {ax.name}: value {v!r} is invalid: {msg}")
        raise InputError(f"[sweep.axes] point {a.name}={x!r}, {b.name}={y!r} is invalid: "
                         f"{msg}")

def _check_size(model: str, axes: tuple[Axis, Axis], chunks: tuple[int, int],
                integration: Integration, direction: str | None) -> None:
    """Refuse a sweep with too many chunks or whose arrays would exceed MAX_STORE_BYTES."""
    from catalogs import bytes_per_point, chunk_grid

    shape = (len(axes[0]), len(axes[1]))
    size = shape[0] * shape[1]
    g0, g1 = chunk_grid(shape, chunks)
    if g0 * g1 > MAX_CHUNKS:
        raise InputError(f"[sweep.chunks] {axes[0].name}={chunks[0]}, "
                         f"{axes[1].name}={chunks[1]} make {g0} x {g1} = "
                         f"{g0 * g1} chunks, more than the limit of {MAX_CHUNKS} chunks per "
                         "sweep; use larger chunks")
    raw = bytes_per_point(model, integration, direction) * size
    if raw > MAX_STORE_BYTES:
        raise InputError(f"the sweep would store {raw / 1e12:.3g} TB uncompressed "
                         f"({size} points x {raw // size} bytes), more than the "
                         f"limit of {MAX_STORE_BYTES / 1e12:.3g} TB ({MAX_STORE_BYTES} "
                         "bytes) per sweep; use fewer points or fewer sample_periods, or "
                         "split it into several sweeps")

def _build_chunks(chunks: Any, axes: tuple[Axis, Axis], along: str | None
                  ) -> tuple[int, int]:
    names = [a.name for a in axes]
    if chunks is None:
        given: dict[str, Any] = {}
    elif isinstance(chunks, Mapping):
        check_keys("[sweep.chunks]", chunks, names)
        given = dict(chunks)
    elif isinstance(chunks, (list, tuple)) and len(chunks) == 2:
        given = dict(zip(names, chunks, strict=True))
    else:
        raise InputError(f"chunks={chunks!r} is not a table; write [sweep.chunks] with "
                         f"{names[0]} = N and {names[1]} = M")
    out = []
    for ax in axes:
        n = len(ax)
        full = ax.name == along
        if ax.name not in given:
            out.append(n if full else min(n, DEFAULT_CHUNK))
            continue
        c = given[ax.name]
        if isinstance(c, bool) or not isinstance(c, int):
            raise InputError(f"[sweep.chunks] {ax.name}={c!r} is not an integer; give points "
                             "per chunk, e.g. 16")
        if c < 1:
            raise InputError(f"[sweep.chunks] {ax.name}={c!r} must be >= 1; give points per "
                             "chunk, e.g. 16")
        if c > n:
            raise InputError(f"[sweep.chunks] {ax.name}={c!r} is larger than the axis "
                             f"({n} points); use at most {n}")
        if full and c != n:
            raise InputError(f"[sweep.chunks] {ax.name}={c!r}: with initial = "
                             f"'continuation' each chunk must hold whole {ax.name} rows "
                             f"({n} points); set it to {n} or remove it")
        out.append(c)
    return out[0], out[1]


def _models() -> tuple[str, ...]:
    from workers import MODELS

    return tuple(MODELS)


def _replace(spec: SweepSpec, **changes: Any) -> SweepSpec:
    kw = dict(name=spec.name, axes=list(spec.axes), model=spec.model, params=dict(spec.params),
              integration=spec.integration, thresholds=spec.thresholds,
              chunks=tuple(spec.chunks), initial=spec.initial, store=spec.store, text=spec.text,
              direction=spec.direction, continuation_axis=spec.continuation_axis)
    kw.update(changes)
    return SweepSpec(**kw)


def parse_spec(text: str, *, store: Any = None, source: str = "spec") -> SweepSpec:
    """Parse and validate a TOML sweep spec.

    Parameters
    ----------
    text : str
        The TOML text (see the module docstring for the format).
    store : path, optional
        Overrides ``[sweep] store`` (relative paths are relative to the working directory).
    source : str
        Where the text came from, for messages.

    Raises
    ------
    InputError
        Malformed TOML or any invalid field, with a one-line message.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = " ".join(str(exc).split())
        raise InputError(f"{source}: malformed TOML: {msg}; fix the syntax") from None
    check_keys(source, data, ("sweep",))
    sweep = data.get("sweep")
    if not isinstance(sweep, Mapping):
        raise InputError(f"{source}: no [sweep] table; start the file with [sweep] and "
                         "name = ..., model = ..., then [sweep.axes]")
    check_keys("[sweep]", sweep, _SWEEP_KEYS)
    if "name" not in sweep:
        raise InputError("[sweep]: missing name; add e.g. name = \"demo\"")
    if "axes" not in sweep:
        raise InputError("[sweep]: missing [sweep.axes]; give two parameters to sweep")
    for key in ("params", "integration", "chunks", "axes"):
        if key in sweep and not isinstance(sweep[key], Mapping):
            raise InputError(f"[sweep] {key}={sweep[key]!r} is not a table; write [sweep.{key}]")
    return SweepSpec(
        name=sweep["name"],
        axes=sweep["axes"],
        model=sweep.get("model", "gear6dof"),
        params=sweep.get("params", {}),
        integration=sweep.get("integration", {}),
        chunks=sweep.get("chunks"),
        initial=sweep.get("initial", "fixed"),
        store=store if store is not None else sweep.get("store", "atlas.zarr"),
        text=text,
        direction=sweep.get("direction"),
        continuation_axis=sweep.get("continuation_axis"),
    )


def load_spec(path: Any, *, store: Any = None) -> SweepSpec:
    """Read, parse and validate a TOML sweep spec file (see :func:`parse_spec`).

    ``store`` overrides the file's ``store``; either is relative to the working directory.
    """
    p = Path(os.fspath(path))
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"spec file {os.fspath(path)!r} does not exist; give the path of a "
                         "TOML sweep spec such as examples/demo.toml") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise InputError(f"spec file {os.fspath(path)!r} cannot be read "
                         f"({type(exc).__name__}); give a readable TOML file") from None
    return parse_spec(text, store=store, source=os.fspath(path))
