"""An independent reference of the FTSO (eq. 11) and the law (eq. 12) in CasADi SX.

Written from the paper's equations as corrected in DESIGN.md §2-§3, never from the
templates or the generated C, so that agreement between the two means something.

Observer, equation k = 1..N from the top (state ŝ = x̂_0..x̂_{n−1}, ξ̂_0..ξ̂_{m−1})::

    d/dt ŝ_k = ŝ_{k+1} + ℓ_k·sig(y − x̂_0)^(k·ι+1)   (+ ψ0·u when k = n; no ŝ_{N+1})

Law: u = ψ0⁻¹·(r^(n) − Σ_{i<n} c_{i+1}·sig(x̂_i − r^(i))^ρ_{i+1} − ξ̂_0), saturated.
Sample order (DESIGN.md §3), per scheme (:data:`SCHEMES`): *predictor* (forward Euler,
classic RK4): u_k = law(x̂_k, r_k), then x̂_{k+1} = Φ(x̂_k, y_k, u_k) with y_k and u_k held
over Ts; *current* (backward Euler): x̂_k = Φ(x̂_{k−1}, y_k, u_{k−1}), then u_k = law(x̂_k, r_k).

Backward Euler is solved here by bisection, not by the generated code's Newton: the
innovation e = y − x̂⁺_0 solves g(e) = e + Σ a_k·sig(e)^(kι+1) = z (a_k = Ts^k·ℓ_k,
z = y − Σ_i Ts^i·b_i, DESIGN.md §3), bracketed in λ = ln|e| between the least single-term
bound and that bound less ln(N+1)/min_k(kι+1), halved :data:`BISECTIONS` times; then
x̂⁺ = x̂ + Ts·f(x̂⁺, y, u) with that e is the fixed point of N sweeps (the chain's shift is
nilpotent, so the N-th sweep is exact).

Gains and powers enter as a parameter vector, so one CasADi function serves every
design of the same structure (orders, scheme, which powers are exactly 1, saturation).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from rftc.designer.design import Design
from rftc.designer.joints import JointsDesign
from rftc.designer.rigs.arm_model import inertia


def sig(z: ca.SX, power: ca.SX, linear: bool) -> ca.SX:
    """sig(z)^a = sign(z)·|z|^a (Definition 1); a power of exactly 1 gives z itself."""
    return z if linear else ca.sign(z) * ca.fabs(z) ** power


@dataclass(frozen=True)
class ControllerStructure:
    """What the CasADi graph depends on; every number else is a parameter."""

    n: int
    m: int
    scheme: str  # a key of SCHEMES
    law_linear: tuple[bool, ...]  # ρ_{i+1} == 1, i = 0..n−1
    observer_linear: tuple[bool, ...]  # k·ι+1 == 1, k = 1..N
    has_u_min: bool
    has_u_max: bool

    @property
    def N(self) -> int:  # noqa: N802 - the paper's name
        return self.n + self.m

    @property
    def n_params(self) -> int:
        return 2 * self.n + 2 * self.N + 4


class _Params:
    """Named views into the parameter vector [c, ρ, ℓ, ϱ, ψ0, Ts, u_min, u_max]."""

    def __init__(self, s: ControllerStructure, p: ca.SX) -> None:
        n, big_n = s.n, s.N
        self.c, self.rho = p[0:n], p[n : 2 * n]
        self.ell, self.varrho = p[2 * n : 2 * n + big_n], p[2 * n + big_n : 2 * n + 2 * big_n]
        self.psi0, self.ts, self.u_min, self.u_max = (p[2 * n + 2 * big_n + i] for i in range(4))


def observer_rhs(s: ControllerStructure, xhat: ca.SX, y: ca.SX, u: ca.SX, p: ca.SX) -> ca.SX:
    """Right-hand side of eq. (11), equations k = 1..N from the top."""
    q = _Params(s, p)
    e = y - xhat[0]
    powers = [sig(e, q.varrho[k - 1], s.observer_linear[k - 1]) for k in range(1, s.N + 1)]
    return observer_rows(s, xhat, powers, u, p)


def observer_rows(s: ControllerStructure, xhat: ca.SX, powers: list[ca.SX], u: ca.SX, p: ca.SX) -> ca.SX:
    """Eq. (11) with the innovation's powers sig(e)^(kι+1) given, k = 1..N."""
    q = _Params(s, p)
    rows = []
    for k in range(1, s.N + 1):
        row = q.ell[k - 1] * powers[k - 1]
        if k < s.N:
            row = xhat[k] + row  # ŝ_{k+1}: xhat is 0-based, so ŝ_{k+1} is xhat[k]
        if k == s.n:
            row = row + q.psi0 * u
        rows.append(row)
    return ca.vertcat(*rows)


def control_law(s: ControllerStructure, xhat: ca.SX, r: ca.SX, p: ca.SX) -> ca.SX:
    """Eq. (12), then the saturation to [u_min, u_max] when the spec sets limits."""
    q = _Params(s, p)
    v = r[s.n] - xhat[s.n]  # r^(n) − ξ̂_0
    for i in range(s.n):
        v = v - q.c[i] * sig(xhat[i] - r[i], q.rho[i], s.law_linear[i])
    u = v / q.psi0
    if s.has_u_min:
        u = ca.fmax(u, q.u_min)
    if s.has_u_max:
        u = ca.fmin(u, q.u_max)
    return u


Rhs = Callable[[ca.SX], ca.SX]


def _euler(f: Rhs, x: ca.SX, ts: ca.SX) -> ca.SX:
    """Forward Euler: x + Ts·f(x)."""
    return x + ts * f(x)


def _rk4(f: Rhs, x: ca.SX, ts: ca.SX) -> ca.SX:
    """Classic Runge–Kutta of order 4."""
    k1 = f(x)
    k2 = f(x + ts / 2 * k1)
    k3 = f(x + ts / 2 * k2)
    k4 = f(x + ts * k3)
    return x + ts / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


#: The explicit integrators, from their textbook formulas for any right-hand side.
EXPLICIT: dict[str, Callable[[Rhs, ca.SX, ca.SX], ca.SX]] = {"euler": _euler, "rk4": _rk4}

#: Halvings of the bracket in ln|e|: its width ln(N+1)/min(kι+1) is below 350 for every
#: admissible design, and 350·2^-64 is below the spacing of doubles near any ln|e|.
BISECTIONS = 64


def innovation_powers(s: ControllerStructure, xhat: ca.SX, y: ca.SX, u: ca.SX, p: ca.SX) -> list[ca.SX]:
    """sig(e)^(kι+1), k = 1..N, at the root e of backward Euler's scalar equation, by bisection.

    The powers are formed from λ = ln|e| directly, so they keep their digits where e
    itself would underflow (|z| near 1e-300 and a small last power).
    """
    q = _Params(s, p)
    h, big_n = q.ts, s.N
    drive = h * q.psi0 * u  # b_i = x̂_i, plus h·ψ0·u for i = n − 1
    # z = y − Σ_i h^i·b_i, nested: (y − x̂_0) − h·(b_1 + h·(b_2 + …)). y − x̂_0 is exact and
    # z is far smaller than y, so z keeps only the rounding of the h·(…) term; this is the
    # order the generated C uses too, which is what lets the one-sample replay agree to
    # round-off (a different order moves z by its last bit, and backward Euler's x̂⁺ with it:
    # DESIGN.md §3)
    nested = ca.SX(0)
    for i in range(big_n - 1, 0, -1):
        b_i = xhat[i] + drive if i == s.n - 1 else xhat[i]
        nested = b_i if i == big_n - 1 else b_i + h * nested
    z = y - xhat[0]
    if s.n == 1:
        z = z - drive
    if big_n > 1:
        z = z - h * nested
    a = [h**k * q.ell[k - 1] for k in range(1, big_n + 1)]
    powers = [ca.SX(1) if s.observer_linear[k - 1] else q.varrho[k - 1] for k in range(1, big_n + 1)]
    ln_w = ca.log(ca.fabs(z))
    hi = ln_w  # the e term's bound |e| ≤ |z|
    least = ca.SX(1)
    for k in range(big_n):
        hi = ca.fmin(hi, (ln_w - ca.log(a[k])) / powers[k])
        least = ca.fmin(least, powers[k])
    lo = hi - math.log(big_n + 1) / least
    for _ in range(BISECTIONS):
        mid = (lo + hi) / 2
        g = ca.exp(mid) + sum((a[k] * ca.exp(powers[k] * mid) for k in range(big_n)), ca.SX(0))
        above = g > ca.fabs(z)
        lo, hi = ca.if_else(above, lo, mid), ca.if_else(above, mid, hi)
    lam = (lo + hi) / 2
    return [ca.sign(z) * ca.exp(powers[k] * lam) for k in range(big_n)]


def _backward_euler(s: ControllerStructure, xhat: ca.SX, y: ca.SX, u: ca.SX, p: ca.SX) -> ca.SX:
    """x̂⁺ = x̂ + Ts·f(x̂⁺, y, u): the innovation by bisection, then N sweeps of the fixed point."""
    powers, h = innovation_powers(s, xhat, y, u, p), _Params(s, p).ts
    x = xhat
    for _ in range(s.N):
        x = xhat + h * observer_rows(s, x, powers, u, p)
    return x


@dataclass(frozen=True)
class ReferenceScheme:
    """One of the reference's integrators and the sample order it is taken in."""

    update: Callable[[ControllerStructure, ca.SX, ca.SX, ca.SX, ca.SX], ca.SX]
    order: str  # "predictor" or "current" (module docstring)
    backward_euler: bool = False  # x̂⁺ = x̂ + Ts·f(x̂⁺, y, u): verify checks its residual

    @property
    def law_after_observe(self) -> bool:
        return self.order == "current"


def _explicit(name: str) -> ReferenceScheme:
    def update(s: ControllerStructure, xhat: ca.SX, y: ca.SX, u: ca.SX, p: ca.SX) -> ca.SX:
        return EXPLICIT[name](lambda z: observer_rhs(s, z, y, u, p), xhat, _Params(s, p).ts)

    return ReferenceScheme(update, "predictor")


#: The reference's own integrators, written from their textbook formulas and never from
#: ``rftc.designer.schemes``; a test fails when the names or the sample orders differ.
SCHEMES: dict[str, ReferenceScheme] = {
    "euler": _explicit("euler"),
    "rk4": _explicit("rk4"),
    "implicit": ReferenceScheme(_backward_euler, "current", backward_euler=True),
}


def reference_scheme(s: ControllerStructure) -> ReferenceScheme:
    if s.scheme not in SCHEMES:
        raise ValueError(f"unknown scheme {s.scheme!r}")
    return SCHEMES[s.scheme]


def observer_update(s: ControllerStructure, xhat: ca.SX, y: ca.SX, u: ca.SX, p: ca.SX) -> ca.SX:
    """Φ(x̂, y, u): eq. (11) integrated over Ts with y and u held, by the structure's scheme."""
    return reference_scheme(s).update(s, xhat, y, u, p)


@lru_cache(maxsize=32)
def controller_functions(s: ControllerStructure) -> dict[str, ca.Function]:
    """law(x̂, r, p) -> u, observe(x̂, y, u, p) -> x̂⁺ and step(x̂, u_prev, y, r, p) -> (u, x̂⁺).

    ``step`` is one sample in the scheme's order from the state the controller holds
    before it (x̂, and u_prev, the input applied since the last sample): predictor
    u = law(x̂), x̂⁺ = Φ(x̂, y, u); current x̂⁺ = Φ(x̂, y, u_prev), u = law(x̂⁺).
    """
    xhat, y, u, u_prev = ca.SX.sym("xhat", s.N), ca.SX.sym("y"), ca.SX.sym("u"), ca.SX.sym("u_prev")
    r, p = ca.SX.sym("r", s.n + 1), ca.SX.sym("p", s.n_params)
    if reference_scheme(s).law_after_observe:
        x_next = observer_update(s, xhat, y, u_prev, p)
        law = control_law(s, x_next, r, p)
    else:
        law = control_law(s, xhat, r, p)
        x_next = observer_update(s, xhat, y, law, p)
    return {
        "law": ca.Function("ref_law", [xhat, r, p], [control_law(s, xhat, r, p)]),
        "observe": ca.Function("ref_observe", [xhat, y, u, p], [observer_update(s, xhat, y, u, p)]),
        "step": ca.Function("ref_step", [xhat, u_prev, y, r, p], [law, x_next]),
    }


@dataclass(frozen=True)
class ReferenceController:
    """A design as (structure, parameter values) for the CasADi reference."""

    structure: ControllerStructure
    params: tuple[float, ...]
    name: str

    @classmethod
    def from_design(cls, design: Design) -> ReferenceController:
        spec = design.spec
        ctrl = spec.controller
        structure = ControllerStructure(
            n=design.n,
            m=design.m,
            scheme=spec.codegen.scheme,
            law_linear=tuple(r == 1 for r in design.rho),
            observer_linear=tuple(v == 1 for v in design.varrho),
            has_u_min=ctrl.u_min is not None,
            has_u_max=ctrl.u_max is not None,
        )
        values = [*design.c, *design.rho, *design.ell, *design.varrho, spec.psi0, spec.ts]
        values += [ctrl.u_min or 0, ctrl.u_max or 0]  # unused when the limit is absent
        return cls(structure, tuple(float(v) for v in values), design.name)

    def initial_state(self, y0: float) -> list[float]:
        """x̂_0 = y_0, every other estimate 0 (DESIGN.md §3)."""
        return [float(y0)] + [0.0] * (self.structure.N - 1)


# ---- J channels coupled through M0(q): eq. (20), the n-link form (DESIGN.md §9) ----
#
# Per joint j the single joint's law (eq. 12) gives the commanded acceleration v_j (ψ0 = 1,
# no saturation of v); the torque is τ = M0(q)·v, each τ_j saturated to its own bounds, and
# joint j's observer (eq. 11, ψ0 = 1) is fed the applied acceleration a_j = (M0(q)⁻¹·τ)_j,
# with q = y the measured positions. Sample order: the scheme's; predictor (τ_k from x̂_k,
# then x̂_{k+1}) or current (backward Euler: x̂_k from y_k and a_{k−1} = M0(y_k)⁻¹·τ_{k−1},
# then τ_k from x̂_k).
# M0 is the spec's constant matrix, or the arm model's inertia(q) in SX at the measured q.
# For J = 1 and M0 = 1/ψ0 these are the single joint's equations: u = v/ψ0 and ψ0·u.


def _m0_sx(design: JointsDesign, q: ca.SX) -> ca.SX:
    spec = design.spec
    if spec.inertia.kind == "model":
        assert spec.model is not None
        rows = inertia([q[j] for j in range(design.J)], spec.model.map(float), ca)
        return ca.vertcat(*[ca.horzcat(*row) for row in rows])
    assert spec.inertia.matrix is not None
    return ca.SX(ca.DM([[float(v) for v in row] for row in spec.inertia.matrix]))


@dataclass
class RefState:
    """The reference's state of J joints: each joint's estimate, the last applied τ, the faults."""

    xhat: list[np.ndarray]
    u: np.ndarray
    fault: int = 0
    faults: int = 0

    def flat(self) -> np.ndarray:
        return np.concatenate(self.xhat)


@dataclass(frozen=True)
class _Channel:
    big_n: int
    offset: int


class ChannelsReference:
    """Eqs. (11), (12) for the J channels of a :class:`~rftc.designer.joints.JointsDesign`,
    coupled by eq. (20), in CasADi SX; ``m0`` (q -> J×J array) overrides M0(q)."""

    def __init__(self, design: JointsDesign, m0: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        self.design, big_j, n = design, design.J, design.n
        self.scheme = design.joints[0].spec.codegen.scheme
        if self.scheme not in SCHEMES:
            raise ValueError(f"the multi-joint reference takes {', '.join(SCHEMES)}, not {self.scheme}")
        #: current order (backward Euler): x̂_k = Φ(x̂_{k−1}, y_k, a_{k−1}), a_{k−1} = M0(y_k)⁻¹·τ_{k−1}, then τ_k = law(x̂_k)
        self.law_after_observe = SCHEMES[self.scheme].law_after_observe
        self.joints, offset = [], 0
        for d in design.joints:
            self.joints.append(_Channel(d.N, offset))
            offset += d.N
        nx = offset
        xhat, y, r, tau_in = ca.SX.sym("xhat", nx), ca.SX.sym("y", big_j), ca.SX.sym("r", big_j * (n + 1)), ca.SX.sym("tau", big_j)
        u_prev = ca.SX.sym("u_prev", big_j)
        m = ca.SX(ca.DM(np.asarray(m0(np.zeros(big_j)), dtype=float))) if m0 is not None and _constant(m0, big_j) else None
        if m0 is not None and m is None:
            raise ValueError("m0 overrides M0 by a constant matrix only")
        m = _m0_sx(design, y) if m is None else m
        laws, updates = [], []
        for j, d in enumerate(design.joints):
            c = ReferenceController.from_design(d)
            s = dataclasses.replace(c.structure, has_u_min=False, has_u_max=False)
            p = list(c.params)
            p[2 * s.n + 2 * s.N] = 1.0  # ψ0: v is the commanded acceleration, a_j enters as it is
            laws.append((s, ca.DM(p), j))
        x_of = lambda x, j: x[self.joints[j].offset : self.joints[j].offset + self.joints[j].big_n]  # noqa: E731

        def law(x: ca.SX) -> ca.SX:
            v = ca.vertcat(*[control_law(s, x_of(x, j), r[j * (n + 1) : (j + 1) * (n + 1)], p) for s, p, j in laws])
            tau = ca.mtimes(m, v)
            out = []
            for j, d in enumerate(design.joints):
                t, ctrl = tau[j], d.spec.controller
                if ctrl.u_min is not None:
                    t = ca.fmax(t, float(ctrl.u_min))
                if ctrl.u_max is not None:
                    t = ca.fmin(t, float(ctrl.u_max))
                out.append(t)
            return ca.vertcat(*out)

        def observe(x: ca.SX, tau: ca.SX) -> ca.SX:
            a = ca.solve(m, tau)
            for s, p, j in laws:
                updates.append(observer_update(s, x_of(x, j), y[j], a[j], p))
            return ca.vertcat(*updates)

        if self.law_after_observe:
            x_next = observe(xhat, u_prev)
            self._step = ca.Function("ref_joints_step", [xhat, y, r, u_prev], [law(x_next), x_next])
        else:
            tau = law(xhat)
            self._step = ca.Function("ref_joints_step", [xhat, y, r, u_prev], [tau, observe(xhat, tau)])
        updates.clear()
        self._law = ca.Function("ref_joints_law", [xhat, y, r], [law(xhat)])
        self._observe = ca.Function("ref_joints_observe", [xhat, y, tau_in], [observe(xhat, tau_in)])
        self._m0 = ca.Function("ref_m0", [y], [m])

    def m0(self, q: np.ndarray) -> np.ndarray:
        """M0(q) as the controller sees it."""
        return np.array(self._m0(np.asarray(q, dtype=float)), dtype=float)

    def initial(self, y0: np.ndarray) -> RefState:
        xs, fault = [], 0
        for ch, y in zip(self.joints, y0):
            x = np.zeros(ch.big_n)
            if math.isfinite(y):
                x[0] = y
            else:
                fault = 1
            xs.append(x)
        return RefState(xs, np.zeros(len(self.joints)), fault, fault)

    def state_from(self, flat: np.ndarray, u: np.ndarray) -> RefState:
        """A state with the given flat estimate (the C's layout: joint blocks in order)."""
        return RefState([np.array(flat[ch.offset : ch.offset + ch.big_n], dtype=float) for ch in self.joints], np.array(u, dtype=float))

    def step(self, s: RefState, y: np.ndarray, r: np.ndarray) -> np.ndarray:
        """One sample; updates ``s`` in place and returns the applied τ. Non-finite input
        holds the state and the last τ (fault 1); a non-finite τ does the same (fault 2)."""
        if not (np.all(np.isfinite(y)) and np.all(np.isfinite(r))):
            s.fault, s.faults = 1, s.faults + 1
            return s.u.copy()
        tau, x_next = self._step(s.flat(), np.asarray(y, dtype=float), np.asarray(r, dtype=float).ravel(), np.asarray(s.u, dtype=float))
        tau = np.array(tau, dtype=float).ravel()
        if not np.all(np.isfinite(tau)):
            s.fault, s.faults = 2, s.faults + 1
            return s.u.copy()
        x = np.array(x_next, dtype=float).ravel()
        s.xhat = [x[ch.offset : ch.offset + ch.big_n] for ch in self.joints]
        s.u, s.fault = tau, 0
        return tau.copy()


def _constant(m0: Callable[[np.ndarray], np.ndarray], big_j: int) -> bool:
    """An override of M0 is taken as a constant matrix (the tests' use): the same at two q."""
    return bool(np.array_equal(np.asarray(m0(np.zeros(big_j))), np.asarray(m0(np.ones(big_j)))))


def nominal_inertia(design: JointsDesign) -> Callable[[np.ndarray], np.ndarray]:
    """q -> M0(q) as the controller sees it, in floats."""
    return ChannelsReference(design).m0
