"""The design space ``rftc tune`` searches, as overrides of the spec's TOML data.

What moves a design's error under a real sensor is the observer's gain at small errors
(issue 10): ι, the observer bandwidth, and whether the observer is linear at all; the
controller's bandwidth and ρ trade error against torque roughness. A candidate is a dict
of dotted keys -> TOML values (``observer.iota``, ``observer.poles.bandwidth``, …), so it
is built and validated exactly like a ``rftc sweep`` point.

- ι: 0 (the linear observer) and −2/q for odd q > 2N: every ι = −p/q the parity rule
  allows in (−1/N, 0) with p = 2, densest near 0 where the sweep's optimum lies.
- A polynomial's bandwidth is scaled by a factor s: a bandwidth table scales
  ``bandwidth`` (and ``kappa`` when stated), a pole list scales every pole, a gain list
  scales gain k by s^k (the same polynomial with its roots scaled). Factors are rounded
  to three significant digits so the tuned spec reads well.
- ρ from a short list in [1/2, 1] (1 is the linear law).
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import numpy as np

from rftc.designer.numbers import format_fraction, format_pole, parse_number, parse_pole

RHOS = tuple(Fraction(x) for x in ("1/2", "3/5", "7/10", "3/4", "4/5", "17/20", "9/10", "19/20", "1"))
OBSERVER_FACTORS = (0.25, 1.5)  # log-uniform range of the observer bandwidth factor
CONTROLLER_FACTORS = (0.5, 2.0)
Q_MAX = 121  # the largest odd denominator of ι = −2/q


def iota_candidates(big_n: int) -> tuple[Fraction, ...]:
    """0 and −2/q for odd q in (2N, Q_MAX]: inside (−1/N, 0), p = 2 even, q odd, reduced."""
    return (Fraction(0), *(Fraction(-2, q) for q in range(2 * big_n + 1, Q_MAX + 1, 2)))


def _text(value: Fraction) -> object:
    """An integer, a terminating decimal ("110.88"), or else an exact fraction ("-2/15")."""
    if value.denominator == 1:
        return int(value)
    den = value.denominator
    for p in (2, 5):
        while den % p == 0:
            den //= p
    if den == 1:
        digits = 0
        while (value * 10**digits).denominator != 1:
            digits += 1
        scaled = abs(value.numerator * 10**digits // value.denominator)
        whole, frac = divmod(scaled, 10**digits)
        return f"{'-' if value < 0 else ''}{whole}.{frac:0{digits}d}"
    return format_fraction(value)


def round_factor(factor: float) -> Fraction:
    return Fraction(f"{factor:.3g}")


def scaled(table: dict[str, Any], factor: Fraction, where: str) -> dict[str, object]:
    """Overrides that scale the polynomial stated in ``table`` (``where`` = its dotted path)."""
    if "gains" in table:
        gains = [parse_number(g, f"{where}.gains") for g in table["gains"]]
        # the coefficient of s^(N-k) scales by factor^k; the controller lists c_1 (of s^0) first
        powers = range(len(gains), 0, -1) if where == "controller" else range(1, len(gains) + 1)
        return {f"{where}.gains": [_text(g * factor**k) for k, g in zip(powers, gains, strict=True)]}
    poles = table["poles"]
    if isinstance(poles, dict):
        out: dict[str, object] = {f"{where}.poles.bandwidth": _text(parse_number(poles["bandwidth"], where) * factor)}
        if "kappa" in poles:
            out[f"{where}.poles.kappa"] = _text(parse_number(poles["kappa"], where) * factor)
        return out
    scaled_poles = []
    for p in poles:
        re_part, im_part = parse_pole(p, f"{where}.poles")
        text = format_pole((re_part * factor, im_part * factor))
        scaled_poles.append(text if im_part else _text(re_part * factor))
    return {f"{where}.poles": scaled_poles}


def random_candidate(base: dict[str, Any], big_n: int, rng: np.random.Generator) -> dict[str, object]:
    """One draw from the space: ι, ρ, observer and controller bandwidth factors."""
    iotas = iota_candidates(big_n)
    out: dict[str, object] = {"observer.iota": _text(iotas[int(rng.integers(len(iotas)))])}
    out["controller.rho"] = _text(RHOS[int(rng.integers(len(RHOS)))])
    lo, hi = OBSERVER_FACTORS
    out.update(scaled(base["observer"], round_factor(float(np.exp(rng.uniform(np.log(lo), np.log(hi))))), "observer"))
    lo, hi = CONTROLLER_FACTORS
    out.update(scaled(base["controller"], round_factor(float(np.exp(rng.uniform(np.log(lo), np.log(hi))))), "controller"))
    return out


def neighbours(base: dict[str, Any], best: dict[str, object], big_n: int, rng: np.random.Generator) -> dict[str, object]:
    """A step from ``best``: the next ι either way, or a bandwidth ×/÷ 1.2, or the next ρ."""
    out = dict(best)
    move = int(rng.integers(4))
    if move == 0:
        iotas = iota_candidates(big_n)
        here = parse_number(best.get("observer.iota", base["observer"]["iota"]), "observer.iota")
        i = min(range(len(iotas)), key=lambda j: abs(iotas[j] - here))
        out["observer.iota"] = _text(iotas[min(max(i + int(rng.choice((-1, 1))), 0), len(iotas) - 1)])
    elif move == 3:
        here_rho = parse_number(best.get("controller.rho", base["controller"]["rho"]), "controller.rho")
        i = min(range(len(RHOS)), key=lambda j: abs(RHOS[j] - here_rho))
        out["controller.rho"] = _text(RHOS[min(max(i + int(rng.choice((-1, 1))), 0), len(RHOS) - 1)])
    else:
        where = "observer" if move == 1 else "controller"
        step = 1.2 if rng.random() < 0.5 else 1 / 1.2
        current = dict(base[where])
        for key, value in best.items():  # best's own scaling, then one step from it
            if key.startswith(f"{where}.poles.") and isinstance(current.get("poles"), dict):
                current["poles"] = {**current["poles"], key.split(".")[-1]: value}
            elif key in (f"{where}.poles", f"{where}.gains"):
                current[key.split(".")[-1]] = value
        # the new factor is taken against the spec's own polynomial, so values stay short
        out.update(scaled(base[where], round_factor(float(factor_of(base[where], current, where)) * step), where))
    return out


def factor_of(base: dict[str, Any], current: dict[str, Any], where: str) -> Fraction:
    """The factor by which ``current``'s polynomial scales ``base``'s (first gain, bandwidth or first pole)."""
    if "gains" in base:  # the first listed gain scales by factor^N (controller) or factor (observer)
        ratio = parse_number(current["gains"][0], where) / parse_number(base["gains"][0], where)
        return Fraction(float(ratio) ** (1 / len(base["gains"]))) if where == "controller" else ratio
    if isinstance(base["poles"], dict):
        return parse_number(current["poles"]["bandwidth"], where) / parse_number(base["poles"]["bandwidth"], where)
    re_b, im_b = parse_pole(base["poles"][0], where)
    re_c, im_c = parse_pole(current["poles"][0], where)
    return re_c / re_b if re_b else im_c / im_b
