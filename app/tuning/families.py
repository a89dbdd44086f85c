"""The two families ``rftc tune`` searches and the bounds it searches them over.

Both families share the same parameters and the same bounds: the disturbance order m,
the observer's bandwidth ω_o, damping ζ_o and real pole κ_o (as κ_o/ω_o), and the
controller's bandwidth ω_c and damping ζ_c, every polynomial in the paper's bandwidth
form (``observer.poles = { bandwidth, damping, kappa }``). The finite-time family adds
ι and ρ; the linear family is ι = 0, ρ = 1 (the linear GPIO and GPI law). The finite-time
family contains the linear one (ι → 0, ρ → 1 are the edges of its ranges), so its best can
only be worse than the linear family's by the search's luck; ``rftc tune`` enqueues the
linear family's best points into the finite-time search to close that gap.

Bounds come from the sampling period Ts and the sensor's delay d (in samples). The loop's
discrete poles are those of its Euler step, 1 − ω·Ts for a real pole at −ω: at ω·Ts = 1 the
step puts it at 0 (deadbeat) and beyond that it alternates in sign and leaves the unit circle
at ω·Ts = 2, so no sampled design carries a bandwidth above ``OMEGA_TS / ((1 + d)·Ts)``
(ω·Ts = 1 per sample of delay); that is the top of ω_o, and ω_c may go a third as high. Both
reach down by a factor of 1000 (ω_o) and 2000 (ω_c), far below any useful design. (The top
was ω·Ts = 0.3 until the ideal sensor's tuned linear design sat on it.) A winner on an edge of
a range (:func:`edges`) is reported, because then the range, not the loop, chose it; the
linear edges of ι and ρ are the finite-time family's own linear member and are reported as
such, not as a warning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from rftc.designer.numbers import format_fraction

FAMILIES = ("finite-time", "linear")
OMEGA_TS = 1.0  # the top of ω_o is OMEGA_TS / ((1 + delay)·Ts): the Euler step's deadbeat bandwidth
SPAN_O, SPAN_C = 1000, 2000  # ω_o reaches down to top/SPAN_O, ω_c to top/SPAN_C (and up to top/3)
ORDERS = (1, 2, 3, 4)  # disturbance order m
DAMPING = (0.25, 2.5)
KAPPA_RATIO = (0.3, 3.0)  # κ_o / ω_o
IOTA_SCALE = (0.0, 0.95)  # ι·N ∈ (−1, 0]: x = −ι·N
RHO = (0.5, 1.0)
Q_MAX = 999  # ι = −2/q with odd q ≤ Q_MAX; x below 2N/Q_MAX is ι = 0
EDGE_SHARE = 0.03  # within 3 % of a range's width (in log for the log ranges) is "on the edge"


@dataclass(frozen=True)
class Bounds:
    """The ranges searched, derived from Ts and the sensor's delay."""

    ts: float
    delay: int
    observer: tuple[float, float]
    controller: tuple[float, float]

    @classmethod
    def derive(cls, ts: float, delay: int) -> Bounds:
        top = OMEGA_TS / ((1 + delay) * ts)
        return cls(ts, delay, (top / SPAN_O, top), (top / SPAN_C, top / 3))

    def words(self, family: str) -> list[str]:
        d = f" and a {self.delay}-sample sensor delay" if self.delay else ""
        lines = [
            f"ω_o ∈ [{self.observer[0]:.3g}, {self.observer[1]:.3g}] rad/s, log-uniform (top: ω·Ts·(1 + delay) = {OMEGA_TS} at Ts = {self.ts:g} s{d})",
            f"ω_c ∈ [{self.controller[0]:.3g}, {self.controller[1]:.3g}] rad/s, log-uniform",
            f"ζ_o, ζ_c ∈ [{DAMPING[0]}, {DAMPING[1]}], κ_o/ω_o ∈ [{KAPPA_RATIO[0]}, {KAPPA_RATIO[1]}] (log-uniform); disturbance order m ∈ {{{', '.join(map(str, ORDERS))}}}",
        ]
        if family == "finite-time":
            lines.append(
                f"ι = −2/q (q odd, the parity rule) nearest −x/N for x ∈ [{IOTA_SCALE[0]}, {IOTA_SCALE[1]}] (x < 2N/{Q_MAX} is ι = 0); ρ ∈ [{RHO[0]}, {RHO[1]}]"
            )
        else:
            lines.append("ι = 0 (the linear GPIO), ρ = 1 (the linear GPI law)")
        return lines


def warm_start(family: str, bounds: Bounds, spec_m: int, spec_iota_x: float, spec_rho: float) -> list[dict[str, float | int]]:
    """The first trials of both studies: the paper's shape (ζ = 1, κ_o = ω_o, the spec's m) on a
    3 × 3 grid of ω_o·Ts·(1 + d) ∈ {0.01, 0.03, 0.1} and ω_c·Ts·(1 + d) ∈ {0.005, 0.015, 0.05}
    (at Ts = 1e-4 s: ω_o ∈ {100, 300, 1000}, ω_c ∈ {50, 150, 500}), the same in both families;
    the finite-time family's at the spec's own ι·N and ρ (clipped to the ranges)."""
    top = 0.3 / ((1 + bounds.delay) * bounds.ts)
    m = min(max(spec_m, ORDERS[0]), ORDERS[-1])
    out: list[dict[str, float | int]] = []
    for wo in (top / 30, top / 10, top / 3):
        for wc in (top / 60, top / 20, top / 6):
            p: dict[str, float | int] = {"m": m, "omega_o": wo, "zeta_o": 1.0, "kappa_ratio": 1.0, "omega_c": wc, "zeta_c": 1.0}
            if family == "finite-time":
                p["iota_x"] = min(max(spec_iota_x, IOTA_SCALE[0]), IOTA_SCALE[1])
                p["rho"] = min(max(spec_rho, RHO[0]), RHO[1])
            out.append(p)
    return out


def snap_iota(x: float, big_n: int) -> Fraction:
    """The ι = −2/q (q odd, > 2N) nearest −x/N; 0 for x below 2N/Q_MAX."""
    if x <= 2 * big_n / Q_MAX:
        return Fraction(0)
    q = 2 * big_n / x
    odd = max(2 * big_n + 1, 2 * round((q - 1) / 2) + 1)
    return Fraction(-2, min(odd, Q_MAX))


def _digits(value: float, digits: int = 3) -> str:
    """A short plain decimal the spec parser reads exactly ("231", "0.73", "1.5e+03" never)."""
    rounded = float(f"{value:.{digits}g}")
    return str(int(rounded)) if rounded == int(rounded) else repr(rounded)


def exact_text(value: Fraction) -> object:
    return int(value) if value.denominator == 1 else format_fraction(value)


def suggest(trial: Any, family: str, bounds: Bounds) -> dict[str, float | int]:
    """The trial's raw parameters (Optuna's ``suggest_*``), the same names in both families."""
    params: dict[str, float | int] = {
        "m": trial.suggest_int("m", ORDERS[0], ORDERS[-1]),
        "omega_o": trial.suggest_float("omega_o", *bounds.observer, log=True),
        "zeta_o": trial.suggest_float("zeta_o", *DAMPING, log=True),
        "kappa_ratio": trial.suggest_float("kappa_ratio", *KAPPA_RATIO, log=True),
        "omega_c": trial.suggest_float("omega_c", *bounds.controller, log=True),
        "zeta_c": trial.suggest_float("zeta_c", *DAMPING, log=True),
    }
    if family == "finite-time":
        params["iota_x"] = trial.suggest_float("iota_x", *IOTA_SCALE)
        params["rho"] = trial.suggest_float("rho", *RHO)
    return params


def overrides(params: dict[str, Any], plant_order: int) -> dict[str, object]:
    """The spec overrides a trial's parameters stand for (values rounded to read well)."""
    m = int(params["m"])
    big_n = plant_order + m
    iota = snap_iota(float(params.get("iota_x", 0.0)), big_n)
    rho = Fraction(_digits(float(params.get("rho", 1.0)), 2))
    omega_o = _digits(params["omega_o"])
    observer: dict[str, object] = {"bandwidth": omega_o, "damping": _digits(params["zeta_o"], 2)}
    if big_n % 2:
        observer["kappa"] = _digits(float(omega_o) * params["kappa_ratio"])
    return {
        "disturbance.order": m,
        "observer.iota": exact_text(iota),
        "observer.poles": observer,
        "controller.rho": exact_text(rho),
        "controller.poles": {"bandwidth": _digits(params["omega_c"]), "damping": _digits(params["zeta_c"], 2)},
    }


def edges(params: dict[str, Any], family: str, bounds: Bounds, plant_order: int) -> list[str]:
    """The parameters of ``params`` that sit on an edge of their range, in words."""
    out = []

    def near(value: float, low: float, high: float, log: bool) -> str | None:
        a, b, v = (math.log(low), math.log(high), math.log(value)) if log else (low, high, value)
        if v - a <= EDGE_SHARE * (b - a):
            return "lower"
        if b - v <= EDGE_SHARE * (b - a):
            return "upper"
        return None

    checks = [
        ("ω_o", params["omega_o"], bounds.observer, True),
        ("ω_c", params["omega_c"], bounds.controller, True),
        ("ζ_o", params["zeta_o"], DAMPING, True),
        ("ζ_c", params["zeta_c"], DAMPING, True),
    ]
    if (plant_order + int(params["m"])) % 2:  # κ_o is a pole only for an odd N
        checks.append(("κ_o/ω_o", params["kappa_ratio"], KAPPA_RATIO, True))
    for name, value, (low, high), log in checks:
        side = near(float(value), low, high, log)
        if side:
            out.append(f"{name} = {float(value):.3g} at the {side} edge of [{low:.3g}, {high:.3g}]")
    if family == "finite-time":  # ι → 0 and ρ → 1 are the linear member, not an edge of the family
        if near(float(params["iota_x"]), *IOTA_SCALE, False) == "upper":
            out.append(f"x = −ι·N = {float(params['iota_x']):.3g} at the upper edge of [{IOTA_SCALE[0]}, {IOTA_SCALE[1]}]")
        if near(float(params["rho"]), *RHO, False) == "lower":
            out.append(f"ρ = {float(params['rho']):.3g} at the lower edge of [{RHO[0]}, {RHO[1]}]")
    if params["m"] == ORDERS[-1]:
        out.append(f"m = {ORDERS[-1]}, the largest order searched")
    return out
