"""The paper's finite-time claim, measured: the FTSO against the linear GPIO on the exact chain.

The design and its linear baseline (same poles) observe the chain x^(n) = ψ0·u + ξ(t)
with ξ a polynomial of degree exactly m − 1 and the plant's input gain equal to the
controller's, so Assumption 1 holds exactly and the chain is sampled exactly
(``chain.py``): a continuous-time observer would reach zero error, and what remains is
each observer's discretisation floor. The claim (Theorem 1): the finite-time observer's
error reaches that floor in finite time, the linear observer's decays exponentially.

For each estimate j (x̂_0..x̂_{n−1}, ξ̂_0..ξ̂_{m−1}), error_j = |estimate − truth| / max|truth|:

- floor_j: the largest error_j over the second half of the run (the chatter's size drifts
  slowly with the state, so a shorter window can sit in a quiet stretch);
- the threshold of j: SETTLE_FACTOR × the larger of the two observers' floors, the same
  level for both, so both are timed to the same accuracy;
- settling time of j: the first sample after which error_j stays below that threshold
  for good; an observer's settling time is the largest over its estimates.

The law uses x̂_0..x̂_{n−1} and ξ̂_0 only; the higher ξ̂_j chatter far above the GPIO's
(their equations have the smallest powers), so both the settling time of the estimates
the law uses and that of all estimates are given.

The floor is also measured at Ts/2: for a discretisation floor it must shrink (a bias,
e.g. ψ_true ≠ ψ0, would not). By how much has two sources. The error system of the
finite-time observer is homogeneous of degree ι with weight r_k = 1 + (k − 1)·ι for
estimate k = 1..N: if ε(t) solves it, so does Λ_λ·ε(λ^ι·t), so sampling with Ts·λ^(−ι)
scales the attractor of estimate k by λ^(r_k): its chatter shrinks like Ts^(r_k/|ι|),
a factor 2^(r_k/|ι|) per halving (``homogeneity_factor``). The forward-Euler observer
also follows the exactly sampled truth with an error of first order in Ts (the GPIO
shows it alone: a factor 2). The measured factor of each estimate lies between the two.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from rftc.designer.design import Design, derive
from rftc.designer.rigs.chain import DEFAULT_REFERENCE, ChainRig
from rftc.verification.reference.compiled import LoopKey
from rftc.verification.studies.chain import SETTLE_FACTOR, ObserverRun, chain_run, floors, time_below
from rftc.verification.studies.chain import reference_key as chain_reference_key

DURATION = 4.0  # s: the GPIO with poles at −40 is at its floor well before the second half
FLOOR_WINDOW = DURATION / 2  # s: the floor is the largest error over the last FLOOR_WINDOW


@dataclass(frozen=True)
class Estimate:
    """One estimate's settling times to the common threshold, and its floors."""

    label: str  # "x^_0", "xi^_1"
    threshold: float  # relative to max|truth|
    ft_settle: float  # s; inf when it never stays below
    linear_settle: float
    ft_floor: float  # at Ts
    linear_floor: float
    ft_floor_half: float  # at Ts/2
    linear_floor_half: float
    ft_bound: float  # 2^(r_k/|ι|): the factor the chatter alone would shrink by

    @property
    def ft_floor_factor(self) -> float:
        """floor(Ts) / floor(Ts/2) of the finite-time observer: > 1 when halving Ts lowers it."""
        return self.ft_floor / self.ft_floor_half if self.ft_floor_half > 0 else math.inf

    @property
    def linear_floor_factor(self) -> float:
        return self.linear_floor / self.linear_floor_half if self.linear_floor_half > 0 else math.inf


@dataclass(frozen=True)
class FiniteTimeStudy:
    """The study of one design: runs at Ts (for the figure) and every estimate's numbers."""

    design: Design
    baseline: Design
    ts: float
    amplitude: float
    frequency: float
    xi_coefficients: tuple[float, ...]
    ft: ObserverRun
    linear: ObserverRun
    estimates: tuple[Estimate, ...]

    @property
    def law_estimates(self) -> tuple[Estimate, ...]:
        """x̂_0..x̂_{n−1} and ξ̂_0: what the control law (eq. 12) reads."""
        return self.estimates[: self.design.n + 1]

    def settle(self, linear: bool, law_only: bool) -> float:
        """The observer's settling time: the latest of its estimates' (s, inf if one never settles)."""
        chosen = self.law_estimates if law_only else self.estimates
        return max(e.linear_settle if linear else e.ft_settle for e in chosen)

    def speedup(self, law_only: bool) -> float:
        """GPIO settling time over the FTSO's: how many times sooner the FTSO settles."""
        ft, lin = self.settle(False, law_only), self.settle(True, law_only)
        return lin / ft if ft > 0 else math.inf


def homogeneity_factor(iota: Fraction, k: int) -> float:
    """2^(r_k/|ι|), r_k = 1 + (k − 1)·ι: what halving Ts divides the chatter of estimate
    k = 1..N by (module docstring); inf for the linear observer (ι = 0), which has none."""
    if iota == 0:
        return math.inf
    return 2.0 ** float((1 + (k - 1) * iota) / -iota)


def estimate_labels(n: int, m: int) -> tuple[str, ...]:
    return (*(f"x^_{i}" for i in range(n)), *(f"xi^_{j}" for j in range(m)))


def at_period(design: Design, ts: Fraction) -> Design:
    """The same design sampled at ``ts`` (the gains do not depend on Ts)."""
    return derive(dataclasses.replace(design.spec, ts=ts))


def _reference(design: Design) -> tuple[float, float]:
    rig = design.spec.rig
    ref = rig.reference if isinstance(rig, ChainRig) else DEFAULT_REFERENCE
    return float(ref.amplitude), float(ref.frequency)


def _studied(design: Design) -> dict[tuple[str, bool], Design]:
    """The study's four runs: (FTSO or GPIO, at Ts/2?) -> the design sampled so."""
    out = {}
    for key, d in (("ft", design), ("linear", design.baseline())):
        for half in (False, True):
            out[key, half] = at_period(d, d.spec.ts / 2) if half else d
    return out


def reference_keys(design: Design) -> set[LoopKey]:
    """The compiled reference loops :func:`finite_time_study` runs (``reference_c``)."""
    return {chain_reference_key(d) for d in _studied(design).values()}


def finite_time_study(design: Design) -> FiniteTimeStudy:
    """The design and its linear baseline on the exact chain at the spec's Ts and at Ts/2."""
    amplitude, frequency = _reference(design)
    runs = {which: chain_run(sampled, DURATION, amplitude, frequency) for which, sampled in _studied(design).items()}
    ft, lin = runs["ft", False], runs["linear", False]
    floor = {key: floors(run.t, run.error, FLOOR_WINDOW) for key, run in runs.items()}
    estimates = []
    for j, label in enumerate(estimate_labels(design.n, design.m)):
        threshold = SETTLE_FACTOR * max(floor["ft", False][j], floor["linear", False][j])
        estimates.append(
            Estimate(
                label,
                float(threshold),
                time_below(ft.t, ft.error[:, j : j + 1], np.array([threshold])),
                time_below(lin.t, lin.error[:, j : j + 1], np.array([threshold])),
                float(floor["ft", False][j]),
                float(floor["linear", False][j]),
                float(floor["ft", True][j]),
                float(floor["linear", True][j]),
                homogeneity_factor(design.spec.observer.iota, j + 1),
            )
        )
    coeffs = tuple(float(c) for c in ft.coefficients)
    return FiniteTimeStudy(design, design.baseline(), float(design.spec.ts), amplitude, frequency, coeffs, ft, lin, tuple(estimates))
