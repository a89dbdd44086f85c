"""``rftc verify`` on the chain for every n, m ∈ 1..4 and a few larger N, double and float,
and the planted faults still caught where the loop amplifies round-off.

Short horizons (1 s at Ts = 1e-3, 1000 samples; the band window is then [0.5, 1] s) keep
each case under a second of CPU; every (n, m, scalar) is its own test so xdist spreads them.

Every order runs once, in double or in float by a checkerboard (float where n + m is odd),
not in both: each n and each m then meets both scalars, as do the two larger N. The
scalar reaches the C through the literal suffixes, the libm wrappers and verify's
tolerances, which do not depend on the order; the order reaches it through the sizes and
loops of the templates, which do not depend on the scalar. What could couple them is a
gain outside float's range, and none is (below). The 18 runs check what the 36 did at half
the cost (each is a whole verify: two compiles, the reference, the C in its children).
The spec is the test suite's chain design (tests/spec_docs.minimal_doc: law poles −10,
observer poles −40, ι = −2/(2N+1), ρ = 9/10) on the default chain rig (ψ_true = 1.25·ψ0,
ξ = the first m of 1 − 0.8t + 0.3t², the default step in ξ). For n = 6, eq. (7) takes
ρ = 9/10 down to ρ_1 = 3/5 and the law does not track within 1 s; ρ = 19/20 (ρ_1 =
19/25) does. Float: every order, since every gain of these designs is far inside
float's range (the largest, ℓ_N = 40^N, is 6.6e12 for N = 8) — the spread of
verification/reference/roundoff.py sizes what float rounding does to the loop.
"""

from __future__ import annotations

import pytest
from mutants import MUTATIONS, write_mutant
from spec_docs import minimal_doc, write

from rftc import derive, parse_spec
from rftc.cli import main
from rftc.pipeline import verify

ORDERS = [(n, m) for n in range(1, 5) for m in range(1, 5)] + [(2, 8), (6, 1)]


def chain_doc(n: int, m: int, scalar: str = "double") -> dict:
    doc = minimal_doc(n, m)
    doc["sampling"]["period"] = "1e-3"
    doc["rig"] = {"kind": "chain", "duration": 1}
    doc["codegen"] = {"scalar": scalar}
    if n >= 6:
        doc["controller"]["rho"] = "19/20"
    return doc


CASES = [(n, m, "float" if (n + m) % 2 else "double") for n, m in ORDERS]


def test_every_order_runs_and_each_n_and_m_meets_both_scalars():
    assert [(n, m) for n, m, _ in CASES] == ORDERS
    for axis in (0, 1):
        for value in {case[axis] for case in CASES[:16]}:
            assert {case[2] for case in CASES[:16] if case[axis] == value} == {"double", "float"}, (axis, value)
    assert {case[2] for case in CASES[16:]} == {"double", "float"}


@pytest.mark.slow
@pytest.mark.parametrize(("n", "m", "scalar"), CASES)
def test_verify_passes_on_the_chain(n, m, scalar):
    reports = verify(derive(parse_spec(chain_doc(n, m, scalar))))
    assert [r.name for r in reports] == ["t", "t_gpic"]
    for rep in reports:
        failed = [(c.name, c.value, c.tolerance) for c in rep.checks if not c.passed]
        assert not failed, (rep.name, failed)
        names = {c.name for c in rep.checks}
        assert {"replay u, one sample", "closed loop max|x_C - x_ref|", "closed loop error band", "law + observe = step"} <= names


FAULTY = [(1, 1), (3, 2), (2, 8)]  # (3, 2): the loop amplifies round-off, its tolerances widen
# N = 2 has no observer equation 3 to flip
FAULT_CASES = [(n, m, mu) for n, m in FAULTY for mu in sorted(MUTATIONS) if not (mu == "sign_eq3" and n + m < 3)]
# The fast tier keeps every fault at (3, 2), where widened tolerances could hide one; the
# paper's design meets them all too (test_verify_command.py). (1, 1) and (2, 8) are slow.
FAULT_PARAMS = [pytest.param(*case, marks=() if case[:2] == (3, 2) else pytest.mark.slow) for case in FAULT_CASES]


@pytest.mark.parametrize(("n", "m", "mutation"), FAULT_PARAMS)
def test_a_planted_fault_fails_verify_on_the_chain(n, m, mutation, tmp_path, capsys):
    doc = chain_doc(n, m)
    spec = write(doc, tmp_path / "s.toml")
    copy = write_mutant(derive(parse_spec(doc)), tmp_path / "c", mutation)
    assert main(["verify", str(spec), "--c-dir", str(copy)]) == 1
    out = capsys.readouterr().out
    assert [ln for ln in out.splitlines() if ln.startswith("t ") and "FAIL" in ln]
    assert not [ln for ln in out.splitlines() if ln.startswith("t_gpic") and "FAIL" in ln]


def test_the_round_off_sensitive_loop_is_held_to_its_spread_and_says_so(tmp_path, capsys):
    assert main(["verify", str(write(chain_doc(3, 2), tmp_path / "s.toml"))]) == 0
    widened = [ln for ln in capsys.readouterr().out.splitlines() if "round-off spread" in ln]
    assert widened and all(ln.startswith("t ") for ln in widened)  # the linear baseline needs no widening
