"""eqs. (11) and (12) of the paper, evaluated straightforwardly in Python (tests only).

Written from the paper and DESIGN.md §2–3, not from the templates: one math.pow per
power term, the sums in the order the paper writes them.
"""

from __future__ import annotations

import math

import scipy.optimize


def sig(z: float, a: float) -> float:
    """Definition 1: sign(z)·|z|^a."""
    return math.copysign(abs(z) ** a, z) if a != 1 else z


def observer_rhs(x: list[float], y: float, u: float, ell, powers, psi0: float, n: int) -> list[float]:
    """eq. (11): equation k (1-based) is ŝ_{k+1} + ℓ_k·sig(y − x̂_0)^(power_k), + ψ0·u at k = n."""
    N = len(x)
    e = y - x[0]
    out = []
    for k in range(1, N + 1):
        value = (x[k] if k < N else 0.0) + ell[k - 1] * sig(e, powers[k - 1])
        if k == n:
            value += psi0 * u
        out.append(value)
    return out


def law(x: list[float], r: list[float], c, rho, psi0: float, n: int, u_min=None, u_max=None) -> float:
    """eq. (12): u = ψ0⁻¹·(r^(n) − Σ c_{i+1}·sig(x̂_i − r^(i))^ρ_{i+1} − ξ̂_0), then saturation."""
    u = (r[n] - sum(c[i] * sig(x[i] - r[i], rho[i]) for i in range(n)) - x[n]) / psi0
    if u_min is not None:
        u = max(u, u_min)
    if u_max is not None:
        u = min(u, u_max)
    return u


def backward_euler(x, y, u, ell, powers, psi0, n, ts) -> list[float]:
    """x⁺ = x + Ts·f(x⁺, y, u) (eq. 11), solved as DESIGN.md §3 derives it: the innovation
    e = y − x⁺_0 is the root of e + Σ_k Ts^k·ℓ_k·sig(e)^(power_k) = y − Σ_i Ts^i·b_i
    (b_i = x_i, + Ts·ψ0·u for i = n − 1), found by Brent's method on [−|z|, |z|]; then x⁺
    from the last equation up."""
    N = len(x)
    b = [x[i] + (ts * psi0 * u if i == n - 1 else 0.0) for i in range(N)]
    z = y - sum(ts**i * b[i] for i in range(N))
    a = [ts**k * ell[k - 1] for k in range(1, N + 1)]

    def g(e: float) -> float:
        return e + sum(a[k] * sig(e, powers[k]) for k in range(N)) - z

    e = 0.0 if z == 0 else scipy.optimize.brentq(g, -abs(z), abs(z), xtol=1e-300, rtol=8.9e-16, maxiter=2000)
    out = [0.0] * N
    for k in range(N, 0, -1):  # equation k: x⁺_{k−1} = x_{k−1} + Ts·(x⁺_k + ℓ_k·sig(e)^p_k + ψ0·u at k = n)
        value = (out[k] if k < N else 0.0) + ell[k - 1] * sig(e, powers[k - 1]) + (psi0 * u if k == n else 0.0)
        out[k - 1] = x[k - 1] + ts * value
    return out


def observer_step(x, y, u, ell, powers, psi0, n, ts, scheme):
    f = lambda z: observer_rhs(z, y, u, ell, powers, psi0, n)  # noqa: E731
    if scheme == "euler":
        return [xi + ts * di for xi, di in zip(x, f(x))]
    if scheme == "implicit":
        return backward_euler(x, y, u, ell, powers, psi0, n, ts)
    k1 = f(x)
    k2 = f([a + ts / 2 * b for a, b in zip(x, k1)])
    k3 = f([a + ts / 2 * b for a, b in zip(x, k2)])
    k4 = f([a + ts * b for a, b in zip(x, k3)])
    return [a + ts / 6 * (p + 2 * q + 2 * s + t) for a, p, q, s, t in zip(x, k1, k2, k3, k4)]


def rk4_stage_errors(x, y, u, ell, powers, psi0, n, ts) -> list[float]:
    """y − x̂_0 at each of the four RK4 stages."""
    f = lambda z: observer_rhs(z, y, u, ell, powers, psi0, n)  # noqa: E731
    k1 = f(x)
    z2 = [a + ts / 2 * b for a, b in zip(x, k1)]
    k2 = f(z2)
    z3 = [a + ts / 2 * b for a, b in zip(x, k2)]
    z4 = [a + ts * b for a, b in zip(x, f(z3))]
    return [y - z[0] for z in (x, z2, z3, z4)]


def magnitude(x, y, u, ell, powers, psi0, n, ts, after=None) -> list[float]:
    """Per component, the sum of |terms| of one Euler step: the scale its round-off obeys.
    For backward Euler pass ``after`` (x⁺): the terms are then those at x⁺."""
    N = len(x)
    if after is not None:
        e = y - after[0]
        out = []
        for k in range(1, N + 1):
            terms = abs(after[k] if k < N else 0.0) + abs(ell[k - 1] * sig(e, powers[k - 1])) + (abs(psi0 * u) if k == n else 0.0)
            out.append(abs(x[k - 1]) + ts * terms)
        return out
    e = y - x[0]
    out = []
    for k in range(1, N + 1):
        terms = abs(x[k] if k < N else 0.0) + abs(ell[k - 1] * sig(e, powers[k - 1])) + (abs(psi0 * u) if k == n else 0.0)
        out.append(abs(x[k - 1]) + ts * terms)
    return out
