"""Public model parameters, their validation, and the physical-to-dimensionless conversion.

This module is the only place where parameter names, defaults, units and rules live, and the only
place where physical inputs become the dimensionless groups of ``docs/model.md``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from ._errors import InputError

__all__ = [
    "MODELS",
    "STIFFNESS_FORMS",
    "ParameterInfo",
    "PARAMETERS",
    "parameter_names",
    "default_parameters",
    "resolve_parameters",
    "ResolvedParameters",
    "with_overrides",
    "GearGeometry",
    "DimensionlessGroups",
    "gear_geometry",
    "dimensionless_groups",
]

MODELS = ("gear6dof", "sdof")
#: first-order state components of each model, in state order (dimensionless); here rather than
#: in :mod:`workers._model` (which re-exports them) so that reading a store needs no numba
STATE_NAMES = {
    "gear6dof": ("u1", "v1", "u2", "v2", "p", "du1", "dv1", "du2", "dv2", "dp"),
    "sdof": ("x", "dx"),
}
STATE_SIZE = {m: len(names) for m, names in STATE_NAMES.items()}
STIFFNESS_FORMS = ("rectangular", "fourier", "harmonic")


@dataclass(frozen=True)
class ParameterInfo:
    """One public parameter: its name, kind, default, unit and rule."""

    name: str
    kind: str  # "float", "int", "floats" (list), "choice"
    default: Any
    unit: str
    description: str
    rule: str  # "positive", "nonnegative", "finite", "positive_int", "choice", ...
    models: tuple[str, ...] = MODELS
    choices: tuple[str, ...] = ()
    bounds: tuple[float, float] | None = None  # open interval, for rule "interval"


_P = ParameterInfo
_G = ("gear6dof",)
PARAMETERS: dict[str, ParameterInfo] = {
    p.name: p
    for p in [
        _P("mesh_frequency", "float", 1.0, "dimensionless",
           "mesh frequency Omega = omega_h / omega_n", "positive"),
        _P("mesh_damping", "float", 0.03, "dimensionless",
           "mesh damping ratio zeta_h = c_h / (2 m_e omega_n)", "nonnegative"),
        _P("load", "float", 0.05, "dimensionless",
           "static mesh force FT = F_T / (k_m b)", "finite"),
        _P("stiffness_harmonics", "floats", (0.2,), "dimensionless",
           "harmonic stiffness amplitudes kappa_j, kappa = 1 + sum kappa_j cos(j Omega tau) "
           "(sdof, and gear6dof with stiffness_form='harmonic')", "stiffness_harmonics"),
        _P("ste_harmonics", "floats", (0.05,), "half-backlash",
           "static transmission error amplitudes e_j, e = sum e_j cos(j Omega tau)", "finite"),
        _P("x0", "float", 1.0, "half-backlash", "initial dynamic transmission error", "finite"),
        _P("v0", "float", 0.0, "dimensionless", "initial DTE velocity (half-backlash per unit tau)",
           "finite"),
        _P("module", "float", 3e-3, "m", "normal module m_n", "positive", _G),
        _P("teeth_pinion", "int", 28, "1", "number of pinion teeth z_1", "teeth", _G),
        _P("teeth_gear", "int", 42, "1", "number of gear teeth z_2", "teeth", _G),
        _P("pressure_angle_deg", "float", 20.0, "degree", "pressure angle alpha", "interval", _G,
           bounds=(0.0, 45.0)),
        _P("face_width", "float", 20e-3, "m", "face width of both gears", "positive", _G),
        _P("density", "float", 7850.0, "kg m-3", "density of both (solid disk) gears", "positive",
           _G),
        _P("mesh_stiffness", "float", 3e8, "N m-1", "mean mesh stiffness k_m", "positive", _G),
        _P("stiffness_ratio", "float", 2.0, "1", "double/single contact stiffness ratio k_d/k_s",
           "ratio", _G),
        _P("half_backlash", "float", 50e-6, "m", "half-backlash b (the length scale)", "positive",
           _G),
        _P("support_stiffness", "float", 6e8, "N m-1", "bearing support stiffness k_b (both gears)",
           "positive", _G),
        _P("support_damping", "float", 0.02, "dimensionless",
           "bearing damping ratio zeta_b (both gears)", "nonnegative", _G),
        _P("friction", "float", 0.05, "dimensionless", "tooth sliding friction coefficient mu",
           "nonnegative", _G),
        _P("stiffness_form", "choice", "rectangular", "", "time-varying mesh stiffness form",
           "choice", _G, choices=STIFFNESS_FORMS),
        _P("harmonics", "int", 15, "1",
           "harmonics H kept by the 'fourier' (period expansion) form", "positive_int", _G),
    ]
}


def _check_model(model: str) -> None:
    if model not in MODELS:
        raise InputError(f"model={model!r} is not a model; use one of {', '.join(MODELS)}")


def parameter_names(model: str) -> tuple[str, ...]:
    """Names of the public parameters of ``model`` ('gear6dof' or 'sdof')."""
    _check_model(model)
    return tuple(n for n, p in PARAMETERS.items() if model in p.models)


def default_parameters(model: str) -> dict[str, Any]:
    """The default parameter set of ``model`` (docs/model.md's illustrative set)."""
    return {n: PARAMETERS[n].default for n in parameter_names(model)}


def _as_float(name: str, value: Any) -> float:
    if isinstance(value, bool):
        raise InputError(f"{name}={value!r} is not a number; give a real number")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}={value!r} is not a number; give a real number") from None
    if not math.isfinite(out):
        raise InputError(f"{name}={value!r} must be finite; give a finite real number")
    return out


def _coerce(info: ParameterInfo, value: Any) -> Any:
    """Parse (strings from the CLI included) and check one value against its rule."""
    name = info.name
    if info.kind == "choice":
        if value not in info.choices:
            raise InputError(f"{name}={value!r} is not allowed; "
                             f"use one of {', '.join(info.choices)}")
        return value
    if info.kind == "floats":
        if isinstance(value, str):
            items = [v for v in value.split(",") if v.strip() != ""]
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            items = [value]
        else:
            try:
                items = list(value)
            except TypeError:
                raise InputError(f"{name}={value!r} is not a list of numbers; "
                                 "give comma-separated numbers such as 0.2,0.05") from None
        out = tuple(_as_float(name, v) for v in items)
        if info.rule == "stiffness_harmonics" and sum(abs(v) for v in out) >= 1.0:
            raise InputError(f"{name}={out!r}: the sum of |kappa_j| must stay below 1 so that the "
                             "mesh stiffness stays positive; use smaller amplitudes")
        return out
    if info.kind == "int":
        if isinstance(value, bool):
            raise InputError(f"{name}={value!r} is not a whole number")
        try:
            f = float(value)
        except (TypeError, ValueError):
            raise InputError(f"{name}={value!r} is not a whole number; give an integer") from None
        if not math.isfinite(f) or f != int(f):
            raise InputError(f"{name}={value!r} is not a whole number; give an integer")
        out = int(f)
        if info.rule == "teeth" and out < 8:
            raise InputError(f"{name}={value!r}: a gear needs at least 8 teeth here; use 8 or more")
        if info.rule == "positive_int" and out < 1:
            raise InputError(f"{name}={value!r} must be a positive integer; use 1 or more")
        return out
    out = _as_float(name, value)
    rule = info.rule
    if rule == "positive" and not out > 0:
        raise InputError(f"{name}={value!r} must be positive ({info.unit}); give a value > 0")
    if rule == "nonnegative" and out < 0:
        raise InputError(f"{name}={value!r} must not be negative ({info.unit}); give a value >= 0")
    if rule == "ratio" and not out >= 1:
        raise InputError(f"{name}={value!r}: k_d/k_s must be >= 1 (double contact is stiffer); "
                         "give a value >= 1")
    if rule == "interval":
        lo, hi = info.bounds
        if not lo < out < hi:
            raise InputError(f"{name}={value!r} must lie in ({lo:g}, {hi:g}) {info.unit}; "
                             f"give a value between {lo:g} and {hi:g}, e.g. {info.default!r}")
    return out


class ResolvedParameters(dict):
    """Parameter values of ``model`` that are parsed and checked: what
    :func:`resolve_parameters` returns (the complete set), or a part of one
    (:meth:`without`, e.g. a sweep's fixed parameters without the swept ones).

    A plain ``dict`` otherwise (JSON, equality, ``{**p}``). :func:`resolve_parameters`,
    :func:`workers.run_chunk` and :func:`workers.run_point` take it as it is, without parsing
    its values again; do not change it in place (``dict(p)`` is a plain, mutable copy).
    """

    __slots__ = ("model",)

    def __init__(self, model: str, values: dict[str, Any]):
        super().__init__(values)
        self.model = model

    def __reduce__(self):  # pickled to dask workers with its model
        return (ResolvedParameters, (self.model, dict(self)))

    def without(self, names) -> ResolvedParameters:
        """These values less ``names`` (still resolved: the names left out fall back to their
        defaults, as in the set they came from)."""
        names = set(names)
        return ResolvedParameters(self.model, {k: v for k, v in self.items() if k not in names})


def resolve_parameters(model: str, overrides: dict[str, Any] | None = None) -> ResolvedParameters:
    """Defaults of ``model`` updated by ``overrides``, every value parsed and validated.

    Parameters
    ----------
    model : {'gear6dof', 'sdof'}
    overrides : dict, optional
        Public parameter names to values; strings (from the CLI) are parsed. A
        :class:`ResolvedParameters` of ``model`` is taken as it is (only the defaults of the
        names it leaves out are added).

    Returns
    -------
    ResolvedParameters
        The complete parameter set (a dict). For 'gear6dof' the geometry is checked too
        (contact ratio in (1, 2)).

    Raises
    ------
    InputError
        For an unknown name or a bad value, with a one-line message naming it.
    """
    if isinstance(overrides, ResolvedParameters) and overrides.model == model:
        if len(overrides) == len(parameter_names(model)):
            return overrides
        return ResolvedParameters(model, {**default_parameters(model), **overrides})
    return _resolve(model, default_parameters(model), overrides)


def with_overrides(base: ResolvedParameters, overrides: dict[str, Any]) -> ResolvedParameters:
    """``resolve_parameters(base.model, {**base, **overrides})`` without parsing ``base``'s
    values again: one grid point of a sweep (``base``: its resolved fixed parameters)."""
    model = base.model
    return _resolve(model, dict(resolve_parameters(model, base)), overrides)


def _resolve(model: str, params: dict[str, Any], overrides: dict[str, Any] | None
             ) -> ResolvedParameters:
    """``params`` (resolved values of ``model``) updated by ``overrides``, parsed and checked."""
    for name, value in (overrides or {}).items():
        if name not in PARAMETERS:
            raise InputError(f"unknown parameter {name!r}; the parameters of model {model!r} are: "
                             f"{', '.join(parameter_names(model))}")
        info = PARAMETERS[name]
        if model not in info.models:
            raise InputError(f"parameter {name!r} does not belong to model {model!r}; its "
                             f"parameters are: {', '.join(parameter_names(model))}")
        params[name] = _coerce(info, value)
    if model == "gear6dof":
        gear_geometry(params)  # raises on a contact ratio outside (1, 2)
    return ResolvedParameters(model, params)


@dataclass(frozen=True)
class GearGeometry:
    """Derived spur-gear geometry (SI units) of docs/model.md, 'Geometry'."""

    pitch_radius_1: float
    pitch_radius_2: float
    base_radius_1: float
    base_radius_2: float
    base_pitch: float
    line_of_action: float  # N1N2
    start_of_contact: float  # L_N1A
    contact_ratio: float  # eps
    pitch_point: float  # xi_P, base pitches from A
    mass_1: float
    mass_2: float
    inertia_1: float
    inertia_2: float
    equivalent_mass: float  # m_e


def gear_geometry(params: dict[str, Any]) -> GearGeometry:
    """Geometry, masses and inertias of the gear pair from its physical parameters."""
    mn, alpha = params["module"], math.radians(params["pressure_angle_deg"])
    rp1, rp2 = mn * params["teeth_pinion"] / 2, mn * params["teeth_gear"] / 2
    rb1, rb2 = rp1 * math.cos(alpha), rp2 * math.cos(alpha)
    ra1, ra2 = rp1 + mn, rp2 + mn
    pb = math.pi * mn * math.cos(alpha)
    n1n2 = (rb1 + rb2) * math.tan(alpha)
    l_n1a = n1n2 - math.sqrt(ra2**2 - rb2**2)
    eps = (math.sqrt(ra1**2 - rb1**2) + math.sqrt(ra2**2 - rb2**2) - n1n2) / pb
    if not 1.0 < eps < 2.0:
        raise InputError(
            f"contact ratio {eps:.4g} from module={mn!r}, teeth_pinion={params['teeth_pinion']!r}, "
            f"teeth_gear={params['teeth_gear']!r}, pressure_angle_deg="
            f"{params['pressure_angle_deg']!r} is outside (1, 2); the model needs 1 < eps < 2: "
            "change the teeth numbers or the pressure angle")
    xi_p = (rb1 * math.tan(alpha) - l_n1a) / pb
    w, rho = params["face_width"], params["density"]
    m1, m2 = rho * math.pi * rp1**2 * w, rho * math.pi * rp2**2 * w
    i1, i2 = m1 * rp1**2 / 2, m2 * rp2**2 / 2
    me = 1.0 / (rb1**2 / i1 + rb2**2 / i2)
    return GearGeometry(rp1, rp2, rb1, rb2, pb, n1n2, l_n1a, eps, xi_p, m1, m2, i1, i2, me)


@dataclass(frozen=True)
class DimensionlessGroups:
    """The dimensionless groups the integrator solves with (docs/model.md, 'Dimensionless form').

    For 'sdof' only ``mesh_frequency``, ``mesh_damping``, ``load``, the harmonics and the
    initial state are meaningful; the bearing groups are zero (rigid).
    """

    model: str
    mesh_frequency: float  # Omega
    mesh_damping: float  # zeta_h
    load: float  # FT
    stiffness_form: str
    stiffness_harmonics: tuple[float, ...]
    ste_harmonics: tuple[float, ...]  # e_j / b
    x0: float
    v0: float
    harmonics: int = 0
    friction: float = 0.0
    contact_ratio: float = 0.0
    pitch_point: float = 0.0
    stiffness_ratio: float = 1.0
    support_frequency_1: float = 0.0  # wb1
    support_frequency_2: float = 0.0  # wb2
    support_damping: float = 0.0  # zeta_b (both)
    mass_ratio_1: float = 0.0  # m_e / m1
    mass_ratio_2: float = 0.0  # m_e / m2
    arm_coefficients: tuple[float, float] = (0.0, 0.0)  # eta(xi) = a + b xi
    natural_frequency: float = 0.0  # omega_n, rad/s (physical, for reference)

    def as_dict(self) -> dict[str, Any]:
        """Plain dict (for JSON output and stored attributes)."""
        return asdict(self)

    def eta(self, xi: float) -> float:
        """Dimensionless friction arm factor eta of a pair at roll position ``xi`` (base pitch)."""
        a, b = self.arm_coefficients
        return a + b * xi

    def __str__(self) -> str:
        names = [f.name for f in fields(self)]
        if self.model == "sdof":  # the gear and bearing groups do not exist in the sdof model
            names = names[: names.index("harmonics")]
        rows = [f"{n} = {getattr(self, n)!r}" for n in names]
        return "\n".join(rows)


def dimensionless_groups(model: str, params: dict[str, Any]) -> DimensionlessGroups:
    """Convert a resolved parameter set into the dimensionless groups of docs/model.md.

    Parameters
    ----------
    model : {'gear6dof', 'sdof'}
    params : dict
        The output of :func:`resolve_parameters`.
    """
    common = dict(
        model=model,
        mesh_frequency=params["mesh_frequency"],
        mesh_damping=params["mesh_damping"],
        load=params["load"],
        stiffness_harmonics=tuple(params["stiffness_harmonics"]),
        ste_harmonics=tuple(params["ste_harmonics"]),
        x0=params["x0"],
        v0=params["v0"],
    )
    if model == "sdof":
        return DimensionlessGroups(stiffness_form="harmonic", **common)
    _check_model(model)
    g = gear_geometry(params)
    km = params["mesh_stiffness"]
    omega_n = math.sqrt(km / g.equivalent_mass)
    kb = params["support_stiffness"]
    wb1 = math.sqrt(kb / (g.mass_1 * omega_n**2))
    wb2 = math.sqrt(kb / (g.mass_2 * omega_n**2))
    me = g.equivalent_mass
    # eta_j = m_e (r_b1 S_1j / I1 + r_b2 S_2j / I2), S_1j = L_N1A + xi p_b, S_2j = N1N2 - S_1j
    c1, c2 = me * g.base_radius_1 / g.inertia_1, me * g.base_radius_2 / g.inertia_2
    a = c1 * g.start_of_contact + c2 * (g.line_of_action - g.start_of_contact)
    b = (c1 - c2) * g.base_pitch
    return DimensionlessGroups(
        stiffness_form=params["stiffness_form"],
        harmonics=params["harmonics"],
        friction=params["friction"],
        contact_ratio=g.contact_ratio,
        pitch_point=g.pitch_point,
        stiffness_ratio=params["stiffness_ratio"],
        support_frequency_1=wb1,
        support_frequency_2=wb2,
        support_damping=params["support_damping"],
        mass_ratio_1=me / g.mass_1,
        mass_ratio_2=me / g.mass_2,
        arm_coefficients=(a, b),
        natural_frequency=omega_n,
        **common,
    )
