"""What only an implicit scheme needs checked: its solve over the whole range of |z|, and
the residual of backward Euler's equations at every sample (README, "rftc verify").

- Solve sweep. From x̂ = 0, u = 0 and y = ±|z| for |z| log-spaced over the range the
  generated code states (``rftc.designer.implicit``), ``NAME_observe`` must give the
  reference's x̂⁺ (bisection, ``rftc.verification.reference.law``) component by component.
  From x̂ = 0 every component is a sum of terms of one sign, so each is compared
  relative to itself: the innovation's powers sig(e)^(kι+1) are seen to their last digits,
  down to |z| = 1e-300, where a C one Newton iteration short is off by ~1e-11.
- Residual. At every sample of the one-sample replay, the C's x̂⁺ from x̂ must satisfy
  x̂⁺ = x̂ + Ts·f(x̂⁺, y, u) with e = y − x̂⁺_0 (exact in floating point), component by
  component, within the round-off the equation itself allows: a few units of the
  precision on each term, plus what the round-off δ of x̂⁺_0's own equation moves the
  innovation's terms by (Ts·ℓ_k·|sig(e ± δ)^(kι+1) − sig(e)^(kι+1)|). The value reported
  is the worst ratio of residual to that bound.
"""

from __future__ import annotations

import math

import numpy as np

from rftc.designer.design import Design
from rftc.designer.implicit import chain_solve
from rftc.verification.harness.build import CLibrary
from rftc.verification.reference.law import ReferenceController, controller_functions

SWEEP_PER_DECADE = 20
ROUND_OFF_UNITS = 4.0  # units of the precision per term in the residual bound


def sweep_points(design: Design) -> np.ndarray:
    """±|z| over the range the generated solve states, log-spaced (every third also negative)."""
    low, high = chain_solve(design, design.spec.ts, design.spec.codegen.scalar).z_range
    decades = math.log10(high) - math.log10(low)
    w = np.logspace(math.log10(low), math.log10(high), int(decades * SWEEP_PER_DECADE) + 1)
    return np.concatenate([w, -w[::3]])


def solve_deviation(design: Design, lib: CLibrary) -> tuple[float, float]:
    """Worst relative deviation of the C's x̂⁺ from the reference's over the sweep, and the
    |z| where it occurs."""
    y = sweep_points(design)
    y = np.array([float(lib.real(v).value) for v in y])  # the C sees its own scalar's y
    ref = ReferenceController.from_design(design)
    observe = controller_functions(ref.structure)["observe"].map(y.size)
    zeros = np.zeros((lib.nx, y.size))
    expected = np.asarray(observe(zeros, y, np.zeros(y.size), np.repeat(np.asarray(ref.params)[:, None], y.size, axis=1))).T
    got = np.empty_like(expected)
    state = lib.init(0.0)
    for i, yi in enumerate(y):
        for j in range(lib.nx):
            state.xhat[j] = 0.0
        lib.observe(state, float(yi), 0.0)
        got[i] = list(state.xhat)
    with np.errstate(divide="ignore", invalid="ignore"):
        dev = np.abs(got - expected) / np.abs(expected)
    dev = np.where(np.isfinite(dev), dev, np.inf)
    worst = np.unravel_index(int(np.argmax(dev)), dev.shape)
    return float(dev[worst]), float(abs(y[worst[0]]))


def residual_ratio(design: Design, start: np.ndarray, after: np.ndarray, y: np.ndarray, u: np.ndarray, real: type[np.floating]) -> float:
    """Worst |x̂⁺ − x̂ − Ts·f(x̂⁺, y, u)| over its round-off bound, all samples and components.

    ``start``/``after``: the state before and after each sample (K, N); ``u``: the input
    the observer was fed; ``real``: the C's scalar type (np.float64 or np.float32).
    """
    eps = float(np.finfo(real).eps)
    n, big_n, ts, psi0 = design.n, design.N, float(design.spec.ts), float(design.spec.psi0)
    ell = np.array([float(v) for v in design.ell])
    varrho = np.array([float(v) for v in design.varrho])
    e = y - after[:, 0]  # exact: y and x̂⁺_0 agree to far more than a factor 2

    def sig(v: np.ndarray) -> np.ndarray:
        return np.sign(v)[:, None] * np.abs(v)[:, None] ** varrho[None, :]

    phi = sig(e)
    shift = np.hstack([after[:, 1:], np.zeros((after.shape[0], 1))])
    drive = np.zeros_like(after)
    drive[:, n - 1] = psi0 * u
    f = shift + ell[None, :] * phi + drive
    residual = after - start - ts * f
    terms = np.abs(after) + np.abs(start) + ts * (np.abs(shift) + ell[None, :] * np.abs(phi) + np.abs(drive))
    # x̂⁺_0 carries the round-off of its own equation (its terms cancel to a small x̂⁺_0 near
    # a zero crossing of y); through e = y − x̂⁺_0 every other equation sees it. sig(e)^a is
    # not Lipschitz at 0 (x̂⁺_0 may round to y itself), so the change is taken as it is:
    # the larger of |sig(e ± δ) − sig(e)|, not a slope times δ
    delta = ROUND_OFF_UNITS * eps * terms[:, 0]
    moved = np.maximum(np.abs(sig(e + delta) - phi), np.abs(sig(e - delta) - phi))
    bound = ROUND_OFF_UNITS * eps * terms + ts * ell[None, :] * moved
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(residual == 0, 0.0, np.abs(residual) / bound)
    ratio = np.where(np.isfinite(ratio), ratio, np.inf)
    assert big_n == after.shape[1]
    return float(ratio.max())
