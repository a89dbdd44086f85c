"""Faults planted in a multi-joint controller's C (the design ``arm``, J = 2).

Each mutation must change the text exactly once; a pattern the generated C no longer
contains raises, so a change of the templates cannot turn the fault tests vacuous.
"""

from __future__ import annotations

import re


def _once(pattern: str, repl, text: str) -> str:
    new, count = re.subn(pattern, repl, text, count=1)
    if count != 1:
        raise AssertionError(f"mutation pattern not found in the generated C: {pattern}")
    return new


def _scaled(m: re.Match, factor: float) -> str:
    return f"{m.group(1)}{float(m.group(2)) * factor!r})"


def swap_reference_row(text: str) -> str:
    """Joint 0's law reads joint 1's reference row (a swapped joint index)."""
    return _once(r"v\[0\] = arm_j0_law_\(x \+ 0, r \+ 0\);", "v[0] = arm_j0_law_(x + 0, r + 3);", text)


def swap_observer_measurement(text: str) -> str:
    """Joint 0's observer is fed joint 1's measurement (a swapped joint index)."""
    return _once(r"arm_j0_observe_\(s->xhat \+ 0, y\[0\], a\[0\]\);", "arm_j0_observe_(s->xhat + 0, y[1], a[0]);", text)


def m0_off(text: str, kind: str, factor: float = 1 + 1e-6) -> str:
    """One entry of M0 off by a relative 1e-6 (the constant M0_01, or the constant part of the model's M0_00)."""
    if kind == "model":
        return _once(r"(m\[0\] = \(\(arm_real\))([-0-9.e]+)\)", lambda m: _scaled(m, factor), text)
    return _once(r"(#define ARM_M0_0_1_ \(\(arm_real\))([-0-9.e]+)\)", lambda m: _scaled(m, factor), text)


def drop_torque_coupling(text: str, kind: str) -> str:
    """τ_0 without M0_01·v_1: the coupling term of τ = M0·v left out."""
    term = r" \+ m\[1\] \* v\[1\]" if kind == "model" else r" \+ ARM_M0_0_1_ \* v\[1\]"
    return _once(term, "", text)


def drop_feed_coupling(text: str, kind: str) -> str:
    """a_0 without its coupling to τ_1: the observers' feed M0⁻¹·τ with a term left out."""
    term = r" - l_1_0 \* a\[1\]" if kind == "model" else r" \+ ARM_INV_M0_0_1_ \* tau\[1\]"
    return _once(term, "", text)


def transpose_m0(text: str, kind: str) -> str:
    """τ = M0ᵀ·v. For a symmetric M0 (every inertia matrix; the spec refuses others) this
    is the same product: the tests show it changes nothing, rather than call it caught."""
    if kind == "model":
        text = _once(r"tau\[0\] = m\[0\] \* v\[0\] \+ m\[1\] \* v\[1\];", "tau[0] = m[0] * v[0] + m[2] * v[1];", text)
        return _once(r"tau\[1\] = m\[2\] \* v\[0\] \+ m\[3\] \* v\[1\];", "tau[1] = m[1] * v[0] + m[3] * v[1];", text)
    text = _once(r"tau\[0\] = ARM_M0_0_0_ \* v\[0\] \+ ARM_M0_0_1_ \* v\[1\];", "tau[0] = ARM_M0_0_0_ * v[0] + ARM_M0_1_0_ * v[1];", text)
    return _once(r"tau\[1\] = ARM_M0_1_0_ \* v\[0\] \+ ARM_M0_1_1_ \* v\[1\];", "tau[1] = ARM_M0_0_1_ * v[0] + ARM_M0_1_1_ * v[1];", text)


FAULTS = {
    "swap_reference_row": lambda t, kind: swap_reference_row(t),
    "swap_observer_measurement": lambda t, kind: swap_observer_measurement(t),
    "m0_off_1e-6": m0_off,
    "drop_torque_coupling": drop_torque_coupling,
    "drop_feed_coupling": drop_feed_coupling,
}
