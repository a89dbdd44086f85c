"""The planar n-link arm in closed form: M(q), C(q, q̇)·q̇, G(q), written once for every backend.

Revolute joints about z, link i along the x axis of its own frame; q_i is joint i's angle
relative to link i − 1, so link i points at the absolute angle θ_i = q_0 + … + q_i, and
q = 0 stretches the arm along the base's +x axis. Link i has length l_i, mass m_i, its
centre of mass at c_i along the link, inertia I_i about that centre (about z) and an
armature a_i (a rotor's inertia reflected through its gearbox, added to M_ii). Gravity
is a vector (g_x, g_y) in the arm's plane, base frame: (g, 0) hangs the stretched arm
down at q = 0 (the single link's K_g·sin q), (0, −g) holds it horizontal, (0, 0) is an
arm moving in a horizontal plane.

Pure Python: the arithmetic is whatever the scalars do, and ``ops`` supplies sin and cos,
so one expression serves CasADi SX (``ops=casadi``, the plant in ``verification/``),
sympy (``ops=sympy``, a printer of the controller's M0(q)), floats (``ops=math``) and numpy
arrays (``ops=numpy``). A module with ``sin`` and ``cos`` is an ``ops``.

The closed form (one fact, reused by every function here). With r_{i,a} = l_a for a < i
and c_i for a = i, link i's centre is p_i = Σ_{a≤i} r_{i,a}·(cos θ_a, sin θ_a), so

    M_jk = a_j·δ_jk + Σ_{i≥max(j,k)} [ I_i + m_i Σ_{a=j..i} Σ_{b=k..i} r_{i,a} r_{i,b} cos(θ_a − θ_b) ],

a constant plus Σ_{a>b} K_jk^{ab}·cos φ_ab with φ_ab = θ_a − θ_b = q_{b+1} + … + q_a.
C(q, q̇)·q̇ = Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q and C's matrix are the Christoffel symbols of that M;
G = ∂V/∂q with V = −Σ_a W_a (g_x cos θ_a + g_y sin θ_a), W_a = m_a c_a + l_a Σ_{i>a} m_i.
The sin and cos of a sum of angles are expanded by the addition formulas from those of
the single q_j (for J = 2, M reads cos q_1 itself; for J = 3, cos(q_1 + q_2) becomes
cos q_1 cos q_2 − sin q_1 sin q_2).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

#: a scalar of any backend: float, Fraction, casadi.SX, a sympy expression, a numpy array
Scalar = Any
Vector = list[Scalar]
Matrix = list[list[Scalar]]


class Ops(Protocol):
    """sin and cos of the backend's scalars (the math, numpy, casadi and sympy modules are Ops)."""

    def sin(self, x: Any, /) -> Any: ...

    def cos(self, x: Any, /) -> Any: ...


@dataclass(frozen=True)
class Link:
    """One link and the joint that drives it (SI units: m, kg, kg·m²).

    Parameters
    ----------
    length : l, joint to the next joint (unused for the last link but by a payload's user)
    mass : m
    com : c, distance from the joint to the centre of mass along the link
    inertia : I, about the centre of mass, about z
    armature : a, added to the joint's diagonal of M (reflected rotor inertia); 0 by default
    """

    length: Scalar
    mass: Scalar
    com: Scalar
    inertia: Scalar
    armature: Scalar = 0


@dataclass(frozen=True)
class ArmParams:
    """The arm: its links from the base out and gravity (g_x, g_y) in the base frame."""

    links: tuple[Link, ...]
    gravity: tuple[Scalar, Scalar]

    @property
    def joints(self) -> int:
        """J, the number of joints (= links)."""
        return len(self.links)

    def map(self, f: Any) -> ArmParams:
        """The same arm with ``f`` applied to every number (Fraction -> float, -> sympy, ...)."""
        links = tuple(Link(f(k.length), f(k.mass), f(k.com), f(k.inertia), f(k.armature)) for k in self.links)
        return ArmParams(links, (f(self.gravity[0]), f(self.gravity[1])))


def _r(p: ArmParams, i: int, a: int) -> Scalar:
    return p.links[a].length if a < i else p.links[i].com


def _terms(p: ArmParams) -> tuple[Matrix, list[list[dict[tuple[int, int], Scalar]]]]:
    """(constant part, {(a, b): K^{ab}} for a > b) of every M_jk, from the module's formula."""
    n = p.joints
    const: Matrix = [[0] * n for _ in range(n)]
    coef: list[list[dict[tuple[int, int], Scalar]]] = [[{} for _ in range(n)] for _ in range(n)]
    for j in range(n):
        for k in range(n):
            if j == k:
                const[j][k] = p.links[j].armature
            for i in range(max(j, k), n):
                const[j][k] = const[j][k] + p.links[i].inertia
                m = p.links[i].mass
                for a in range(j, i + 1):
                    for b in range(k, i + 1):
                        term = m * _r(p, i, a) * _r(p, i, b)
                        if a == b:
                            const[j][k] = const[j][k] + term
                        else:
                            key = (max(a, b), min(a, b))
                            coef[j][k][key] = coef[j][k].get(key, 0) + term
    return const, coef


class _Angles:
    """sin and cos of the partial sums q_{b+1} + … + q_a (b = −1: the absolute angle θ_a).

    Built by the angle-addition formulas from sin q_j and cos q_j, each asked of ``ops`` at
    most once: at most 2J transcendental calls per evaluation whatever J, where one call
    per sum would be O(J²) (and the plant evaluates the rhs 16 times per sample).
    """

    def __init__(self, q: Vector, ops: Ops) -> None:
        self._q, self._ops = q, ops
        self._memo: dict[tuple[str, int, int], Scalar] = {}

    def sin(self, b: int, a: int) -> Scalar:
        return self._get("s", b, a)

    def cos(self, b: int, a: int) -> Scalar:
        return self._get("c", b, a)

    def _get(self, f: str, b: int, a: int) -> Scalar:
        key = (f, b, a)
        if key not in self._memo:
            if a == b + 1:
                self._memo[key] = (self._ops.sin if f == "s" else self._ops.cos)(self._q[a])
            else:  # sum to a − 1, then add q_a
                s0, c0, sa, ca = self.sin(b, a - 1), self.cos(b, a - 1), self.sin(a - 1, a), self.cos(a - 1, a)
                self._memo[key] = s0 * ca + c0 * sa if f == "s" else c0 * ca - s0 * sa
        return self._memo[key]


def _check(q: Vector, p: ArmParams) -> None:
    if len(q) != p.joints:
        raise ValueError(f"expected {p.joints} joint values, got {len(q)}")


def inertia(q: Vector, p: ArmParams, ops: Ops) -> Matrix:
    """M(q), the J×J joint-space inertia matrix (symmetric, positive definite).

    Parameters
    ----------
    q : J joint angles [rad]
    p : the arm
    ops : sin and cos of q's backend

    Returns
    -------
    J lists of J scalars, M[j][k].
    """
    _check(q, p)
    return _inertia(_terms(p), _Angles(q, ops))


def _inertia(terms: tuple[Matrix, list[list[dict[tuple[int, int], Scalar]]]], angles: _Angles) -> Matrix:
    const, coef = terms
    n = len(const)
    out: Matrix = [[0] * n for _ in range(n)]
    for j in range(n):
        for k in range(j, n):
            value = const[j][k]
            for (a, b), c in coef[j][k].items():
                value = value + c * angles.cos(b, a)
            out[j][k] = value
            out[k][j] = value  # the same expression object: symmetric by construction
    return out


def inertia_derivative(q: Vector, p: ArmParams, ops: Ops, i: int) -> Matrix:
    """∂M/∂q_i, from the closed form (each cos φ_ab contributes −sin φ_ab when b < i ≤ a)."""
    _check(q, p)
    return _derivative(_terms(p)[1], _Angles(q, ops), i)


def _derivative(coef: list[list[dict[tuple[int, int], Scalar]]], angles: _Angles, i: int) -> Matrix:
    n = len(coef)
    out: Matrix = [[0] * n for _ in range(n)]
    for j in range(n):
        for k in range(n):
            for (a, b), c in coef[j][k].items():
                if b < i <= a:
                    out[j][k] = out[j][k] - c * angles.sin(b, a)
    return out


def _derivatives(coef: list[list[dict[tuple[int, int], Scalar]]], angles: _Angles) -> list[Matrix]:
    """∂M/∂q_i for every i, from one set of terms and one set of angles."""
    return [_derivative(coef, angles, i) for i in range(len(coef))]


def coriolis_matrix(q: Vector, qd: Vector, p: ArmParams, ops: Ops) -> Matrix:
    """C(q, q̇) from the Christoffel symbols, C_jk = Σ_i ½(∂_i M_jk + ∂_k M_ji − ∂_j M_ki)·q̇_i.

    This choice makes Ṁ − 2C skew-symmetric (the passivity property a test checks).
    """
    _check(q, p)
    _check(qd, p)
    n = p.joints
    dm = _derivatives(_terms(p)[1], _Angles(q, ops))
    out: Matrix = [[0] * n for _ in range(n)]
    for j in range(n):
        for k in range(n):
            for i in range(n):
                out[j][k] = out[j][k] + (dm[i][j][k] + dm[k][j][i] - dm[j][k][i]) * qd[i] / 2
    return out


def coriolis(q: Vector, qd: Vector, p: ArmParams, ops: Ops) -> Vector:
    """C(q, q̇)·q̇ = Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q, the Coriolis and centrifugal torques [N·m]."""
    _check(q, p)
    _check(qd, p)
    return _coriolis(_derivatives(_terms(p)[1], _Angles(q, ops)), qd)


def _coriolis(dm: list[Matrix], qd: Vector) -> Vector:
    n = len(dm)
    out: Vector = []
    for j in range(n):
        acc: Scalar = 0
        for k in range(n):
            for i in range(n):
                acc = acc + (dm[i][j][k] - dm[j][k][i] / 2) * qd[i] * qd[k]
        out.append(acc)
    return out


def dynamics(q: Vector, qd: Vector, p: ArmParams, ops: Ops) -> tuple[Matrix, Vector, Vector]:
    """(M(q), C(q, q̇)·q̇, G(q)), the same expressions as :func:`inertia`, :func:`coriolis`
    and :func:`gravity`, from one set of M's terms and one set of sin and cos of the angles."""
    _check(q, p)
    _check(qd, p)
    terms, angles = _terms(p), _Angles(q, ops)
    return _inertia(terms, angles), _coriolis(_derivatives(terms[1], angles), qd), _gravity(p, angles)


def _weights(p: ArmParams) -> Vector:
    """W_a = m_a c_a + l_a Σ_{i>a} m_i: the first moment of mass that link a's angle swings."""
    out: Vector = []
    for a, link in enumerate(p.links):
        w = link.mass * link.com
        for outer in p.links[a + 1 :]:
            w = w + link.length * outer.mass
        out.append(w)
    return out


def gravity(q: Vector, p: ArmParams, ops: Ops) -> Vector:
    """G(q) = ∂V/∂q, the torques [N·m] the motors must give to hold the arm still.

    G_k = Σ_{a≥k} W_a (g_x sin θ_a − g_y cos θ_a).
    """
    _check(q, p)
    return _gravity(p, _Angles(q, ops))


def _gravity(p: ArmParams, angles: _Angles) -> Vector:
    gx, gy = p.gravity
    w = _weights(p)
    terms = [w[a] * (gx * angles.sin(-1, a) - gy * angles.cos(-1, a)) for a in range(p.joints)]
    out: Vector = []
    for k in range(p.joints):
        acc = terms[k]
        for t in terms[k + 1 :]:
            acc = acc + t
        out.append(acc)
    return out


def potential_energy(q: Vector, p: ArmParams, ops: Ops) -> Scalar:
    """V(q) = −Σ_i m_i g·p_i [J], zero when every centre of mass is on the base's y axis."""
    _check(q, p)
    gx, gy = p.gravity
    angles, w = _Angles(q, ops), _weights(p)
    out: Scalar = 0
    for a in range(p.joints):
        out = out - w[a] * (gx * angles.cos(-1, a) + gy * angles.sin(-1, a))
    return out


def kinetic_energy(q: Vector, qd: Vector, p: ArmParams, ops: Ops) -> Scalar:
    """T = ½ q̇ᵀ M(q) q̇ [J]."""
    m = inertia(q, p, ops)
    out: Scalar = 0
    for j in range(p.joints):
        for k in range(p.joints):
            out = out + m[j][k] * qd[j] * qd[k] / 2
    return out


def solve_spd(m: Matrix, b: Vector) -> Vector:
    """x with M x = b for a symmetric positive definite M, by LDLᵀ (no square root, no pivoting).

    Only + − × ÷ on the entries, so it runs on every backend; for the small J of an arm
    it is the whole of "M⁻¹": no general inverse is ever formed.
    """
    n = len(b)
    lower: Matrix = [[0] * n for _ in range(n)]
    d: Vector = [0] * n
    for j in range(n):
        dj = m[j][j]
        for k in range(j):
            dj = dj - lower[j][k] * lower[j][k] * d[k]
        d[j] = dj
        for i in range(j + 1, n):
            lij = m[i][j]
            for k in range(j):
                lij = lij - lower[i][k] * lower[j][k] * d[k]
            lower[i][j] = lij / dj
    z: Vector = []
    for i in range(n):
        zi = b[i]
        for k in range(i):
            zi = zi - lower[i][k] * z[k]
        z.append(zi)
    x: Vector = [0] * n
    for i in reversed(range(n)):
        xi = z[i] / d[i]
        for k in range(i + 1, n):
            xi = xi - lower[k][i] * x[k]
        x[i] = xi
    return x


def inverse_dynamics(q: Vector, qd: Vector, qdd: Vector, p: ArmParams, ops: Ops) -> Vector:
    """τ = M(q) q̈ + C(q, q̇) q̇ + G(q) (no friction, no disturbance)."""
    m, c, g = dynamics(q, qd, p, ops)
    out: Vector = []
    for j in range(p.joints):
        acc = c[j] + g[j]
        for k in range(p.joints):
            acc = acc + m[j][k] * qdd[k]
        out.append(acc)
    return out


def forward_dynamics(q: Vector, qd: Vector, tau: Vector, p: ArmParams, ops: Ops) -> Vector:
    """q̈ = M(q)⁻¹ (τ − C(q, q̇) q̇ − G(q)), by :func:`solve_spd`."""
    m, c, g = dynamics(q, qd, p, ops)
    return solve_spd(m, [tau[j] - c[j] - g[j] for j in range(p.joints)])
