"""Slow, straightforward reference implementations of the gearatlas model.

Written from ``docs/model.md`` alone (not from ``workers/``), so that the tests compare the compiled
kernel with an independent derivation: the geometry and the physical-to-dimensionless
conversion, the ``sdof`` (Kahraman-Singh) oscillator, the 5-DOF ``gear6dof`` equations with the
three stiffness forms, pair load sharing, pitch-point-switching friction with moving arms,
backlash with back-side contact and static transmission error.

Everything is integrated with :func:`scipy.integrate.solve_ivp` (DOP853 by default, rtol 1e-10,
atol 1e-12) *piece by piece* between the coefficient switches of each mesh period (contact-ratio
change, pitch point), so that no step straddles a discontinuity of the coefficients. The phase
of every piece is computed from its integer period index, never from an accumulated time. The
backlash function itself is continuous (only its slope jumps), which the adaptive step control
resolves.

State layout used here (10 states for ``gear6dof``)::

    [u1, v1, u2, v2, p, u1', v1', u2', v2', p']

and ``[X, X']`` for ``sdof``. Time is the dimensionless ``tau``; the mesh period is
``T = 2 pi / Omega`` and the mesh phase ``s = frac(tau / T)``.

Also here: a Benettin largest-Lyapunov-exponent estimate from the tangent (variational)
equation renormalised once per period, a numpy period finder for Poincare samples, and the
analytic linear frequency responses (``sdof`` and the linearised 5-DOF system).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import quad, solve_ivp

__all__ = [
    "GEAR6DOF_DEFAULTS",
    "SDOF_DEFAULTS",
    "Geometry",
    "Model",
    "geometry",
    "make_model",
    "initial_state",
    "dte",
    "simulate",
    "poincare",
    "lle",
    "monodromy",
    "find_period",
    "line_amplitude",
    "frf_sdof",
    "frf_5dof",
    "d_fourier",
]

#: docs/model.md's illustrative default parameter sets (SI units unless stated): the sdof model's,
#: which gear6dof shares, and gear6dof's on top of them. ``mesh_frequency``,
#: ``harmonics``, ``stiffness_harmonics``, ``x0`` and ``v0`` are not fixed by docs/model.md: tests
#: always pass them explicitly when they matter.
SDOF_DEFAULTS: dict = {
    "mesh_frequency": 1.0,
    "mesh_damping": 0.03,
    "load": 0.05,
    "stiffness_harmonics": (0.2,),
    "ste_harmonics": (0.05,),
    "x0": 1.0,
    "v0": 0.0,
}

GEAR6DOF_DEFAULTS: dict = {
    **SDOF_DEFAULTS,
    "module": 3e-3,
    "teeth_pinion": 28,
    "teeth_gear": 42,
    "pressure_angle_deg": 20.0,
    "face_width": 20e-3,
    "density": 7850.0,
    "mesh_stiffness": 3e8,
    "stiffness_ratio": 2.0,
    "half_backlash": 50e-6,
    "support_stiffness": 6e8,
    "support_damping": 0.02,
    "friction": 0.05,
    "stiffness_form": "rectangular",
    "harmonics": 15,
}


@dataclass(frozen=True)
class Geometry:
    """Gear geometry, inertias and the derived stiffnesses of docs/model.md (SI units).

    Attributes are named as in docs/model.md: pitch, base and addendum radii, base pitch ``p_b``,
    the length ``n1n2`` of the line of action between the tangency points, ``l_n1a`` (start of
    active contact from N1), contact ratio ``eps``, pitch point roll position ``xi_p`` (base
    pitches from A), masses, polar inertias, the equivalent mass ``m_e``, single/double-contact
    stiffnesses ``k_s``/``k_d`` and the natural frequency ``omega_n``.
    """

    r_p1: float
    r_p2: float
    r_b1: float
    r_b2: float
    r_a1: float
    r_a2: float
    p_b: float
    n1n2: float
    l_n1a: float
    eps: float
    xi_p: float
    m1: float
    m2: float
    i1: float
    i2: float
    m_e: float
    k_s: float
    k_d: float
    omega_n: float


def geometry(params: dict) -> Geometry:
    """Geometry and physical derived quantities of a ``gear6dof`` parameter set (docs/model.md)."""
    p = {**GEAR6DOF_DEFAULTS, **params}
    m_n = float(p["module"])
    z1 = float(p["teeth_pinion"])
    z2 = float(p["teeth_gear"])
    alpha = math.radians(float(p["pressure_angle_deg"]))
    r_p1, r_p2 = m_n * z1 / 2.0, m_n * z2 / 2.0
    r_b1, r_b2 = r_p1 * math.cos(alpha), r_p2 * math.cos(alpha)
    r_a1, r_a2 = r_p1 + m_n, r_p2 + m_n
    p_b = math.pi * m_n * math.cos(alpha)
    n1n2 = (r_b1 + r_b2) * math.tan(alpha)
    l_n1a = n1n2 - math.sqrt(r_a2**2 - r_b2**2)
    eps = (math.sqrt(r_a1**2 - r_b1**2) + math.sqrt(r_a2**2 - r_b2**2) - n1n2) / p_b
    xi_p = (r_b1 * math.tan(alpha) - l_n1a) / p_b
    rho, w = float(p["density"]), float(p["face_width"])
    m1 = rho * math.pi * r_p1**2 * w
    m2 = rho * math.pi * r_p2**2 * w
    i1, i2 = m1 * r_p1**2 / 2.0, m2 * r_p2**2 / 2.0
    m_e = 1.0 / (r_b1**2 / i1 + r_b2**2 / i2)
    k_m = float(p["mesh_stiffness"])
    rho_k = float(p["stiffness_ratio"])
    # k_m = k_s + (eps - 1)(k_d - k_s) with k_d = rho_k k_s
    k_s = k_m / (1.0 + (eps - 1.0) * (rho_k - 1.0))
    k_d = rho_k * k_s
    omega_n = math.sqrt(k_m / m_e)
    return Geometry(r_p1, r_p2, r_b1, r_b2, r_a1, r_a2, p_b, n1n2, l_n1a, eps, xi_p,
                    m1, m2, i1, i2, m_e, k_s, k_d, omega_n)


def d_fourier(s: np.ndarray | float, d: float, harmonics: int) -> np.ndarray:
    """docs/model.md's ``D(s)``: the H-term Fourier series of the indicator ``s < d`` on [0, 1)."""
    s = np.asarray(s, dtype=float)
    out = np.full(s.shape, d)
    for j in range(1, harmonics + 1):
        out = out + (math.sin(2 * math.pi * j * d) * np.cos(2 * math.pi * j * s)
                     + (1.0 - math.cos(2 * math.pi * j * d)) * np.sin(2 * math.pi * j * s)) / (
                         math.pi * j)
    return out


@dataclass(frozen=True)
class Model:
    """Dimensionless model, as integrated (docs/model.md "Dimensionless form").

    For ``kind == "sdof"`` only ``omega, zeta_h, load, kappa_h, ste`` are used. ``form`` is the
    stiffness form of ``gear6dof``. Friction arms enter through the linear law
    ``eta(xi) = eta_a + eta_b xi`` (xi in base pitches from A). ``friction_series`` (fourier
    form, friction expanded) holds the H-harmonic Fourier coefficients ``(a0, a, b)`` of the
    friction factor ``phi = sum_j lambda_j k_j / k`` and of the moment factor
    ``psi = sum_j eta_j lambda_j k_j / k``; None means they are used exactly (piecewise).
    """

    kind: str
    omega: float
    zeta_h: float
    load: float
    ste: tuple = ()
    kappa_h: tuple = ()
    form: str = "harmonic"
    harmonics: int = 0
    eps: float = 1.5
    xi_p: float = 0.5
    kappa_s: float = 1.0
    kappa_d: float = 1.0
    mu: float = 0.0
    eta_a: float = 0.0
    eta_b: float = 0.0
    wb1: float = 1.0
    wb2: float = 1.0
    zeta_b1: float = 0.0
    zeta_b2: float = 0.0
    r1: float = 0.0
    r2: float = 0.0
    friction_series: tuple | None = None
    extra: dict = field(default_factory=dict, compare=False)

    @property
    def period(self) -> float:
        """Mesh period in dimensionless time, ``2 pi / Omega``."""
        return 2.0 * math.pi / self.omega

    @property
    def n_state(self) -> int:
        return 2 if self.kind == "sdof" else 10

    # -- periodic coefficients -------------------------------------------------------------
    def breaks(self) -> list[float]:
        """Phases in [0, 1] at which coefficients switch within one mesh period."""
        if self.kind == "sdof" or (self.form == "harmonic" and self.mu == 0.0):
            return [0.0, 1.0]
        if self.form == "fourier" and (self.mu == 0.0 or self.friction_series is not None):
            return [0.0, 1.0]
        d = self.eps - 1.0
        cands = [0.0, 1.0, d]
        if 0.0 < self.xi_p < 1.0:
            cands.append(self.xi_p)
        if 0.0 < self.xi_p - 1.0 < d:
            cands.append(self.xi_p - 1.0)
        return sorted(set(c for c in cands if 0.0 <= c <= 1.0))

    def piece(self, s_mid: float) -> tuple:
        """Piecewise-constant coefficients on the piece containing phase ``s_mid``.

        Returns ``(kappa_const, shares, lambdas)``: the rectangular stiffness (or None when
        kappa is a smooth function of the phase), the load share ``k_j / k`` of pairs 0 and 1
        (exact rectangular sharing), and the friction directions.
        """
        d = self.eps - 1.0
        double = s_mid < d
        shares = (0.5, 0.5) if double else (1.0, 0.0)
        lambdas = tuple(-1.0 if (s_mid + j) < self.xi_p else 1.0 for j in (0, 1))
        kappa = None
        if self.kind == "gear6dof" and self.form == "rectangular":
            kappa = self.kappa_d if double else self.kappa_s
        return kappa, shares, lambdas

    def kappa(self, s: float) -> float:
        """Dimensionless stiffness ``k / k_m`` at phase ``s`` (smooth forms)."""
        if self.kind == "sdof" or self.form == "harmonic":
            return 1.0 + sum(k * math.cos(2 * math.pi * (j + 1) * s)
                             for j, k in enumerate(self.kappa_h))
        if self.form == "fourier":
            dd = float(d_fourier(s, self.eps - 1.0, self.harmonics))
            return self.kappa_s + (self.kappa_d - self.kappa_s) * dd
        d = self.eps - 1.0
        return self.kappa_d if (s % 1.0) < d else self.kappa_s

    def exact_friction(self, s: float) -> tuple[float, float]:
        """Exact ``phi(s)`` and ``psi(s)`` (without mu) of the rectangular pair sharing."""
        _, (w0, w1), (l0, l1) = self.piece(s)
        phi = l0 * w0 + l1 * w1
        psi = (l0 * w0 * (self.eta_a + self.eta_b * s)
               + l1 * w1 * (self.eta_a + self.eta_b * (s + 1.0)))
        return phi, psi

    def ste_value(self, s: float) -> tuple[float, float, float]:
        """``e, de/dtau, d2e/dtau2`` at phase ``s``."""
        e = de = dde = 0.0
        for j, ej in enumerate(self.ste, start=1):
            c, sn = math.cos(2 * math.pi * j * s), math.sin(2 * math.pi * j * s)
            w = j * self.omega
            e += ej * c
            de -= ej * w * sn
            dde -= ej * w * w * c
        return e, de, dde


def _f(x: float) -> float:
    """Backlash function with half-backlash 1 (back-side contact below -1)."""
    if x > 1.0:
        return x - 1.0
    if x < -1.0:
        return x + 1.0
    return 0.0


def _df(x: float) -> float:
    return 1.0 if abs(x) > 1.0 else 0.0


def _fourier_coefficients(func, breaks: list[float], harmonics: int) -> tuple:
    """``(a0, a_k, b_k)`` of a piecewise-smooth 1-periodic ``func`` by adaptive quadrature."""
    def integrate(g):
        return sum(quad(g, a, b, limit=200, epsabs=1e-13, epsrel=1e-12)[0]
                   for a, b in zip(breaks[:-1], breaks[1:], strict=True))
    a0 = integrate(func)
    ak = np.array([2 * integrate(lambda s, k=k: func(s) * math.cos(2 * math.pi * k * s))
                   for k in range(1, harmonics + 1)])
    bk = np.array([2 * integrate(lambda s, k=k: func(s) * math.sin(2 * math.pi * k * s))
                   for k in range(1, harmonics + 1)])
    return a0, ak, bk


def _series(coef: tuple, s: float) -> float:
    a0, ak, bk = coef
    k = np.arange(1, ak.size + 1)
    return float(a0 + ak @ np.cos(2 * math.pi * k * s) + bk @ np.sin(2 * math.pi * k * s))


def make_model(model: str, params: dict | None = None, *,
               fourier_friction: str = "expanded") -> Model:
    """Convert a (partial) public parameter set into the dimensionless :class:`Model`.

    ``fourier_friction`` ('expanded' or 'exact'): in the ``fourier`` form, also truncate the
    friction factor and moment factor to H harmonics (the period expansion of every periodic
    coefficient, which docs/model.md allows), or keep them exact (piecewise).
    """
    params = dict(params or {})
    if model == "sdof":
        p = {**SDOF_DEFAULTS, **params}
        return Model(kind="sdof", omega=float(p["mesh_frequency"]),
                     zeta_h=float(p["mesh_damping"]), load=float(p["load"]),
                     ste=tuple(map(float, np.atleast_1d(p["ste_harmonics"]))),
                     kappa_h=tuple(map(float, np.atleast_1d(p["stiffness_harmonics"]))))
    if model != "gear6dof":
        raise ValueError(model)
    p = {**GEAR6DOF_DEFAULTS, **params}
    g = geometry(p)
    k_m = float(p["mesh_stiffness"])
    kb = float(p["support_stiffness"])
    wb1 = math.sqrt(kb / (g.m1 * g.omega_n**2))
    wb2 = math.sqrt(kb / (g.m2 * g.omega_n**2))
    # eta_j = m_e (r_b1 S_1j / I1 + r_b2 S_2j / I2), S_1j = L_N1A + xi_j p_b, S_2j = N1N2 - S_1j
    a1, a2 = g.r_b1 / g.i1, g.r_b2 / g.i2
    eta_a = g.m_e * (a1 * g.l_n1a + a2 * (g.n1n2 - g.l_n1a))
    eta_b = g.m_e * (a1 - a2) * g.p_b
    m = Model(kind="gear6dof", omega=float(p["mesh_frequency"]),
                 zeta_h=float(p["mesh_damping"]), load=float(p["load"]),
                 ste=tuple(map(float, np.atleast_1d(p["ste_harmonics"]))),
                 kappa_h=tuple(map(float, np.atleast_1d(p["stiffness_harmonics"]))),
                 form=str(p["stiffness_form"]), harmonics=int(p["harmonics"]),
                 eps=g.eps, xi_p=g.xi_p, kappa_s=g.k_s / k_m, kappa_d=g.k_d / k_m,
                 mu=float(p["friction"]), eta_a=eta_a, eta_b=eta_b, wb1=wb1, wb2=wb2,
                 zeta_b1=float(p["support_damping"]), zeta_b2=float(p["support_damping"]),
                 r1=g.m_e / g.m1, r2=g.m_e / g.m2, extra={"geometry": g})
    if m.form == "fourier" and fourier_friction == "expanded" and m.mu != 0.0:
        br = Model.breaks(dataclasses.replace(m, form="rectangular"))
        phi = _fourier_coefficients(lambda s: m.exact_friction(s)[0], br, m.harmonics)
        psi = _fourier_coefficients(lambda s: m.exact_friction(s)[1], br, m.harmonics)
        m = dataclasses.replace(m, friction_series=(phi, psi))
    elif fourier_friction not in ("expanded", "exact"):
        raise ValueError(fourier_friction)
    return m


def initial_state(m: Model, x0: float = 1.0, v0: float = 0.0, *,
                  static_bearings: bool = False) -> np.ndarray:
    """State with DTE ``x0`` and DTE velocity ``v0`` at tau = 0.

    The bearings start at rest, at zero or (``static_bearings``) at their static deflection
    under the static mesh force ``FT``: ``v1 = -(m_e/m1) FT / wb1^2``, ``v2 = +(m_e/m2) FT /
    wb2^2``; ``p`` is chosen so that ``X = v1 - v2 + p - e = x0``.
    """
    e, de, _ = m.ste_value(0.0)
    if m.kind == "sdof":
        return np.array([x0, v0], dtype=float)
    y = np.zeros(10)
    if static_bearings:
        y[1] = -m.r1 * m.load / m.wb1**2
        y[3] = m.r2 * m.load / m.wb2**2
    y[4] = x0 + e - y[1] + y[3]
    y[9] = v0 + de
    return y


def dte(m: Model, y: np.ndarray, s: float | np.ndarray = 0.0) -> np.ndarray:
    """DTE ``X`` of state(s) ``y`` (last axis = state) at phase(s) ``s``."""
    y = np.asarray(y)
    if m.kind == "sdof":
        return y[..., 0]
    s = np.asarray(s, dtype=float)
    e = np.zeros(s.shape)
    for j, ej in enumerate(m.ste, start=1):
        e = e + ej * np.cos(2 * math.pi * j * s)
    return y[..., 1] - y[..., 3] + y[..., 4] - e


def _branch(region: int | None):
    """Backlash function and slope on a fixed contact region (None: decide from the state)."""
    if region is None:
        return _f, _df
    if region == 1:
        return (lambda x: x - 1.0), (lambda x: 1.0)
    if region == -1:
        return (lambda x: x + 1.0), (lambda x: 1.0)
    return (lambda x: 0.0), (lambda x: 0.0)


def _rhs_factory(m: Model, n: int, piece: tuple, tangent: bool, region: int | None = None):
    """Right-hand side on one piece of period ``n`` (phase from the integer index).

    ``region`` fixes the backlash branch (1 tooth contact, 0 separated, -1 back-side contact)
    so that the right-hand side is smooth between the boundary-crossing events.
    """
    bf, bdf = _branch(region)
    T = m.period
    t_n = n * T
    kappa_c, shares, lambdas = piece
    zeta2 = 2.0 * m.zeta_h
    kh = tuple(m.kappa_h)
    ste = tuple(m.ste)
    omega = m.omega

    def phase(t):
        return (t - t_n) / T

    if m.kind == "sdof":
        def rhs(t, y):
            s = phase(t)
            kap = 1.0
            force = m.load
            for j, k in enumerate(kh, start=1):
                kap += k * math.cos(2 * math.pi * j * s)
            for j, ej in enumerate(ste, start=1):
                force += ej * (j * omega) ** 2 * math.cos(2 * math.pi * j * s)
            x, xd = y[0], y[1]
            acc = force - zeta2 * xd - kap * bf(x)
            if not tangent:
                return np.array([xd, acc])
            dx, dxd = y[2], y[3]
            return np.array([xd, acc, dxd, -zeta2 * dxd - kap * bdf(x) * dx])
        return rhs

    w0, w1 = shares
    l0, l1 = lambdas
    mu = m.mu
    a_fric = mu * (l0 * w0 + l1 * w1)           # sum_j mu lambda_j k_j/k
    c1, k1 = 2 * m.zeta_b1 * m.wb1, m.wb1**2
    c2, k2 = 2 * m.zeta_b2 * m.wb2, m.wb2**2
    r1, r2 = m.r1, m.r2
    load = m.load
    eta_a, eta_b = m.eta_a, m.eta_b

    series = m.friction_series

    def coeffs(s):
        kap = kappa_c if kappa_c is not None else m.kappa(s)
        if series is not None:  # fourier form, friction factors expanded too
            return kap, mu * _series(series[0], s), mu * _series(series[1], s), *ste_at(s)
        # moving arms: eta_j at xi_j = s + j
        b_fric = mu * (l0 * w0 * (eta_a + eta_b * s) + l1 * w1 * (eta_a + eta_b * (s + 1.0)))
        return kap, a_fric, b_fric, *ste_at(s)

    def ste_at(s):
        e = de = 0.0
        for j, ej in enumerate(ste, start=1):
            ang = 2 * math.pi * j * s
            e += ej * math.cos(ang)
            de -= ej * j * omega * math.sin(ang)
        return e, de

    def rhs(t, y):
        s = phase(t)
        kap, a_fric, b_fric, e, de = coeffs(s)
        u1, v1, u2, v2, p, u1d, v1d, u2d, v2d, pd = y[:10]
        x = v1 - v2 + p - e
        xd = v1d - v2d + pd - de
        f = kap * bf(x) + zeta2 * xd
        ff = a_fric * f
        out = np.empty(20 if tangent else 10)
        out[0], out[1], out[2], out[3], out[4] = u1d, v1d, u2d, v2d, pd
        out[5] = -c1 * u1d - k1 * u1 + r1 * ff
        out[6] = -c1 * v1d - k1 * v1 - r1 * f
        out[7] = -c2 * u2d - k2 * u2 - r2 * ff
        out[8] = -c2 * v2d - k2 * v2 + r2 * f
        out[9] = load - f - b_fric * f
        if tangent:
            d = y[10:]
            dxx = d[1] - d[3] + d[4]
            dxd = d[6] - d[8] + d[9]
            df = kap * bdf(x) * dxx + zeta2 * dxd
            out[10:15] = d[5:10]
            out[15] = -c1 * d[5] - k1 * d[0] + r1 * a_fric * df
            out[16] = -c1 * d[6] - k1 * d[1] - r1 * df
            out[17] = -c2 * d[7] - k2 * d[2] - r2 * a_fric * df
            out[18] = -c2 * d[8] - k2 * d[3] + r2 * df
            out[19] = -df - b_fric * df
        return out

    return rhs


def _pieces(m: Model) -> list[tuple[float, float, tuple]]:
    """``(s_start, s_end, coefficients)`` of each piece of a mesh period."""
    b = m.breaks()
    return [(sa, sb, m.piece(0.5 * (sa + sb))) for sa, sb in zip(b[:-1], b[1:], strict=True)]


def _region(m: Model, piece: tuple, y: np.ndarray, t: float, n: int) -> int:
    """Contact region of state ``y`` at time ``t``: 1 contact, 0 separated, -1 back side.

    On a boundary (``|X -+ 1| <= 1e-11``) the side it is heading to decides, from ``X'`` or,
    if that vanishes, from ``X''`` (well defined there since ``f(+-1) = 0``).
    """
    s = (t - n * m.period) / m.period
    e, de, dde = m.ste_value(s)
    if m.kind == "sdof":
        x, xd = y[0], y[1]
    else:
        x = y[1] - y[3] + y[4] - e
        xd = y[6] - y[8] + y[9] - de
    tol = 1e-11
    for level, outside in ((1.0, 1), (-1.0, -1)):
        if abs(x - level) <= tol:
            heading = xd
            if abs(xd) <= tol:
                acc = _rhs_factory(m, n, piece, False, 0)(t, np.asarray(y[:m.n_state]))
                heading = acc[1] if m.kind == "sdof" else acc[6] - acc[8] + acc[9] - dde
            return outside if heading * outside > 0 else 0
    return 1 if x > 1.0 else (-1 if x < -1.0 else 0)


def _event_functions(m: Model, n: int, region: int) -> list:
    """Terminal events for leaving ``region``: ``(event, new_region)`` pairs.

    Directional, so that a restart exactly on the boundary just crossed does not fire again.
    """
    T = m.period

    def make(level: float, direction: int):
        if m.kind == "sdof":
            def ev(t, y):
                return y[0] - level
        else:
            def ev(t, y):
                e, _, _ = m.ste_value((t - n * T) / T)
                return y[1] - y[3] + y[4] - e - level
        ev.terminal = True
        ev.direction = direction
        return ev

    if region == 1:
        return [(make(1.0, -1), 0)]
    if region == -1:
        return [(make(-1.0, 1), 0)]
    return [(make(1.0, 1), 1), (make(-1.0, -1), -1)]


def _integrate_piece(m: Model, n: int, piece: tuple, ta: float, tb: float, y: np.ndarray, *,
                     region: int | None = None, tangent: bool = False,
                     t_eval: np.ndarray | None = None, rtol: float, atol: float, method: str,
                     events: bool = True):
    """Integrate from ``ta`` to ``tb`` inside one coefficient piece.

    Returns ``(end_state, region, t_eval_times, t_eval_states)``; ``region`` is the contact
    region at the end (pass it to the next piece; None = decide from the state).
    """
    ts_out, ys_out = [], []
    t = ta
    y = np.array(y, dtype=float)
    if events and region is None:
        region = _region(m, piece, y, t, n)
    if not events:
        region = None
    for _ in range(100000):
        rhs = _rhs_factory(m, n, piece, tangent, region)
        evs = _event_functions(m, n, region) if events else []
        te = None
        if t_eval is not None:
            te = np.concatenate([t_eval[(t_eval >= t) & (t_eval < tb)], [tb]])
        sol = solve_ivp(rhs, (t, tb), y, method=method, rtol=rtol, atol=atol, t_eval=te,
                        events=[ev for ev, _ in evs] or None)
        if sol.status == -1:
            raise RuntimeError(sol.message)
        if t_eval is not None:
            keep = sol.t < tb
            ts_out.append(sol.t[keep])
            ys_out.append(sol.y[:, keep].T)
        if sol.status == 1:  # a boundary crossing: restart there on the new region
            i = next(i for i, tt in enumerate(sol.t_events) if tt.size)
            t = float(sol.t_events[i][0])
            y = sol.y_events[i][0].copy()
            region = evs[i][1]
            if t_eval is not None:
                t_eval = t_eval[t_eval > t]
            if tb - t <= 1e-14 * max(1.0, abs(tb)):
                break
            continue
        y = sol.y[:, -1].copy()
        break
    else:
        raise RuntimeError("too many backlash boundary crossings in one piece")
    if t_eval is not None:
        return y, region, np.concatenate(ts_out), np.concatenate(ys_out)
    return y, region, None, None


def simulate(m: Model, y0: np.ndarray, n_periods: int, *, rtol: float = 1e-10,
             atol: float = 1e-12, method: str = "DOP853",
             dense: int = 0, dense_from: int = 0, events: bool = True) -> dict:
    """Integrate ``n_periods`` mesh periods from ``y0`` at tau = 0.

    Parameters
    ----------
    m, y0 : the model and the initial state.
    n_periods : number of whole mesh periods.
    rtol, atol, method : passed to :func:`scipy.integrate.solve_ivp`.
    dense : if > 0, also return ``dense`` equally spaced samples per period for periods
        ``dense_from .. n_periods - 1`` (phase ``k / dense``).
    events : locate the backlash boundary crossings ``X = +-1`` as events and integrate each
        contact region with its own smooth right-hand side (default); False integrates across
        the kinks of the backlash function (less accurate, for comparison).

    Returns
    -------
    dict with ``strobe`` (``n_periods + 1`` states at tau = n T, n = 0..n_periods) and, if
    ``dense``, ``tau`` and ``states``.
    """
    pieces = _pieces(m)
    y = np.array(y0, dtype=float)
    strobe = [y.copy()]
    taus, states = [], []
    T = m.period
    opts = {"rtol": rtol, "atol": atol, "method": method, "events": events}
    region = None
    for n in range(n_periods):
        want = dense if (dense and n >= dense_from) else 0
        for sa, sb, piece in pieces:
            ta, tb = n * T + sa * T, n * T + sb * T
            t_eval = None
            if want:
                ph = np.arange(want) / want
                t_eval = n * T + ph[(ph >= sa) & (ph < sb)] * T
            y, region, ts, ys = _integrate_piece(m, n, piece, ta, tb, y, region=region,
                                                 t_eval=t_eval, **opts)
            if want:
                taus.append(ts)
                states.append(ys)
        strobe.append(y.copy())
    out = {"strobe": np.array(strobe)}
    if dense:
        out["tau"] = np.concatenate(taus)
        out["states"] = np.concatenate(states)
    return out


def poincare(m: Model, y0: np.ndarray, transient: int, samples: int, **kw) -> np.ndarray:
    """States at tau = (transient + k) T for k = 0 .. samples - 1."""
    return simulate(m, y0, transient + samples - 1, **kw)["strobe"][transient:]


def _tangent_periods(m: Model, z: np.ndarray, n0: int, periods: int, *, renormalise: bool,
                     **opts) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate state + tangent over whole periods: (z, log growth per period, start states)."""
    ns = m.n_state
    pieces = _pieces(m)
    T = m.period
    region = None
    logs = np.empty(periods)
    starts = np.empty((periods, ns))
    for i in range(periods):
        n = n0 + i
        starts[i] = z[:ns]
        for sa, sb, piece in pieces:
            z, region, _, _ = _integrate_piece(m, n, piece, n * T + sa * T, n * T + sb * T, z,
                                               region=region, tangent=True, **opts)
        g = np.linalg.norm(z[ns:])
        logs[i] = math.log(g)
        if renormalise:
            z[ns:] /= g
    return z, logs, starts


def lle(m: Model, y0: np.ndarray, transient: int, periods: int, *, rtol: float = 1e-10,
        atol: float = 1e-12, method: str = "DOP853", seed: int = 0,
        events: bool = True, states: bool = False) -> tuple:
    """Largest Lyapunov exponent per unit tau: tangent equation, renormalised every period.

    Benettin et al. (1980): the tangent vector of the variational equation is integrated along
    the trajectory and renormalised once per mesh period; LLE = sum(log growth) / elapsed tau.
    The coefficient switches are in time (not state-dependent) and the backlash function is
    continuous, so no saltation matrix is needed. The transient is integrated first (without
    the tangent). Returns ``(lle, running_estimates)``, and with ``states`` also the states at
    the start of each of the ``periods`` periods (a Poincare section).
    """
    opts = {"rtol": rtol, "atol": atol, "method": method, "events": events}
    y = simulate(m, y0, transient, **opts)["strobe"][-1]
    d = np.random.default_rng(seed).standard_normal(m.n_state)
    z = np.concatenate([y, d / np.linalg.norm(d)])
    _, logs, strobe = _tangent_periods(m, z, transient, periods, renormalise=True, **opts)
    running = np.cumsum(logs) / (np.arange(1, periods + 1) * m.period)
    if states:
        return float(running[-1]), running, strobe
    return float(running[-1]), running


def monodromy(m: Model, y: np.ndarray, n0: int = 0, periods: int = 1, *, rtol: float = 1e-10,
              atol: float = 1e-12, method: str = "DOP853") -> tuple[np.ndarray, np.ndarray]:
    """Monodromy matrix over ``periods`` mesh periods starting from state ``y`` at period ``n0``.

    Column k is the tangent solution started from the k-th unit vector. Its eigenvalues are the
    Floquet multipliers of a periodic orbit through ``y``; ``log(max |mu|) / (periods T)`` is
    then the exact largest Lyapunov exponent. Returns ``(matrix, end_state)``.
    """
    ns = m.n_state
    cols = []
    end = None
    for k in range(ns):
        z = np.concatenate([np.asarray(y, dtype=float), np.eye(ns)[k]])
        z, _, _ = _tangent_periods(m, z, n0, periods, renormalise=False, rtol=rtol,
                                   atol=atol, method=method)
        cols.append(z[ns:])
        end = z[:ns]
    return np.array(cols).T, end


def find_period(samples: np.ndarray, tol: float = 1e-6, max_period: int = 32) -> int:
    """Smallest ``n <= max_period`` with ``max |P[k + n] - P[k]| < tol`` (0 if none).

    ``samples`` is 1-D (e.g. stroboscopic DTE) or 2-D (samples x state); the comparison uses
    the whole window of samples.
    """
    p = np.asarray(samples, dtype=float)
    if p.ndim == 1:
        p = p[:, None]
    for n in range(1, max_period + 1):
        if n >= p.shape[0]:
            break
        if np.max(np.abs(p[n:] - p[:-n])) < tol:
            return n
    return 0


def line_amplitude(tau: np.ndarray, x: np.ndarray, omega: float) -> float:
    """Amplitude of the ``cos/sin(omega tau)`` component of ``x`` sampled over whole periods."""
    c = 2.0 * np.mean(x * np.cos(omega * tau))
    s = 2.0 * np.mean(x * np.sin(omega * tau))
    return float(math.hypot(c, s))


def frf_sdof(omega: np.ndarray, zeta: float, e1: float) -> np.ndarray:
    """Steady DTE amplitude of ``X'' + 2 zeta X' + X = FT + e1 Omega^2 cos(Omega tau)``."""
    omega = np.asarray(omega, dtype=float)
    return np.abs(e1 * omega**2 / (1.0 - omega**2 + 2j * zeta * omega))


def frf_5dof(m: Model, omega: np.ndarray, e1: float, kappa: float = 1.0) -> np.ndarray:
    """Steady DTE amplitude of the linearised 5-DOF system (no separation, friction off).

    With constant stiffness ``kappa`` and ``X > 1`` throughout, the mesh force is
    ``F = FT + kappa (X - X_s) + 2 zeta_h X'``. For STE ``e = e1 cos(Omega tau)`` the complex
    amplitudes ``V1, V2, P`` solve::

        (wb1^2 - W^2 + 2 i zeta_b1 wb1 W) V1 = -(m_e/m1) K (V1 - V2 + P - e1)
        (wb2^2 - W^2 + 2 i zeta_b2 wb2 W) V2 = +(m_e/m2) K (V1 - V2 + P - e1)
        -W^2 P = -K (V1 - V2 + P - e1),           K = kappa + 2 i zeta_h W

    and the DTE amplitude is ``|V1 - V2 + P - e1|``.
    """
    out = []
    for w in np.atleast_1d(np.asarray(omega, dtype=float)):
        kk = kappa + 2j * m.zeta_h * w
        b1 = m.wb1**2 - w**2 + 2j * m.zeta_b1 * m.wb1 * w
        b2 = m.wb2**2 - w**2 + 2j * m.zeta_b2 * m.wb2 * w
        r1, r2 = m.r1, m.r2
        a = np.array([
            [b1 + r1 * kk, -r1 * kk, r1 * kk],
            [-r2 * kk, b2 + r2 * kk, -r2 * kk],
            [kk, -kk, -w**2 + kk],
        ], dtype=complex)
        rhs = np.array([r1 * kk * e1, -r2 * kk * e1, kk * e1], dtype=complex)
        v1, v2, p = np.linalg.solve(a, rhs)
        out.append(abs(v1 - v2 + p - e1))
    return np.array(out)
