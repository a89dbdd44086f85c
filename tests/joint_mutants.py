"""Faults planted in a multi-joint controller's C (the design ``arm``, J = 2).

Each mutation must change the text exactly once; a pattern the generated C no longer
contains raises, so a change of the templates cannot turn the fault tests vacuous.
"""

from __future__ import annotations

import re

from mutants import constructor, drop_power_factor, flip_observer_sign, scale_constant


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


# ---- the single joint's faults (tests/mutants.py), planted in joint 0 of the arm's C ----


def observe_before_law(text: str, kind: str) -> str:
    """In the step: every observer advanced (with the last torques) before the law computes τ_k."""
    law = "arm_law_(s->xhat, m, r, t);" if kind == "model" else "arm_law_(s->xhat, r, t);"
    # the observers' y is ``seen`` where an innovation limit may replace it
    seen = "seen" if "seen[j] = y[j];" in text else "y"
    observe = f"arm_observe_(s, m, {seen}, t);" if kind == "model" else f"arm_observe_(s, {seen}, t);"
    text = _once(re.escape(f"    {observe}\n"), "", text)
    return _once(re.escape(f"    {law}\n"), f"    {observe.replace(', t);', ', s->u);')}\n    {law}\n", text)


def _in_body(text: str, signature: str, statement: str) -> str:
    """``statement`` first in the body of the function whose definition starts with ``signature``."""
    text = _once(r"#include <math.h>\n", "#include <math.h>\n#include <stdlib.h>\n", text)
    return _once(rf"(\n{re.escape(signature)}[^\n]*\n\{{\n)", lambda m: f"{m.group(1)}    {statement}\n", text)


def fault_path_returns(text: str, value: str) -> str:
    """The non-finite input's path writes ``value`` instead of the last applied torques."""
    return _once(r"(s->fault = 1;\n\s*s->faults \+= 1;\n\s*for \(j = 0; j < ARM_J; \+\+j\) tau\[j\] = )s->u\[j\];", lambda m: f"{m.group(1)}{value};", text)


def no_restart(text: str) -> str:
    """fault = 2 holds the estimate as it was (the multi-joint C before issue 27's fix), on both paths."""
    # the last two in the step: the non-finite paths (an innovation limit's "max_rejects in a
    # row" restarts come first and stay)
    found = list(re.finditer(r"\n\s*arm_restart_\(s, y\);\n(\s*s->fault = 2;)", text))
    if len(found) < 2:
        raise AssertionError("mutation pattern not found twice in the generated C: arm_restart_ before fault = 2")
    for m in reversed(found[-2:]):
        text = text[: m.start()] + "\n" + m.group(1) + text[m.end() :]
    return text


#: the single joint's MUTATIONS (``tests/mutants.py``) in joint 0, and faults of the C API
SINGLE_JOINT_FAULTS = {
    "gain_l1_1e-6": lambda t, kind: scale_constant(t, "ARM_J0_L1_", 1 + 1e-6),
    "gain_c1_1e-6": lambda t, kind: scale_constant(t, "ARM_J0_C1_", 1 + 1e-6),
    "sign_eq3": lambda t, kind: flip_observer_sign(t, "arm_j0", 3),
    "observe_before_law": observe_before_law,
    "power_rho1": lambda t, kind: scale_constant(t, "ARM_J0_RHO1_", 13 / 12),
    "power_missing_factor": lambda t, kind: drop_power_factor(t),
    "fault_path_1e30": lambda t, kind: fault_path_returns(t, "(arm_real)1e30"),
    "no_restart": lambda t, kind: no_restart(t),
}

#: C that takes its process down (the single joint's CRASHES), in the functions verify calls
CRASHES = {
    "null_write_in_step": lambda t, kind: _in_body(t, "void arm_step(", "*(volatile int *)0 = 0;"),
    "abort_in_step": lambda t, kind: _in_body(t, "void arm_step(", "abort();"),
    "exit_in_step": lambda t, kind: _in_body(t, "void arm_step(", "exit(3);"),
    "null_write_in_law": lambda t, kind: _in_body(t, "void arm_law(", "*(volatile int *)0 = 0;"),
    "null_write_in_run": lambda t, kind: _in_body(t, "void arm_run(", "*(volatile int *)0 = 0;"),
    "abort_on_load": lambda t, kind: constructor(t, "abort();"),
}
