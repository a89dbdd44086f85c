"""Known faults planted in a copy of the generated C (``designer.codegen`` output).

Each mutation must change the text; a pattern that no longer matches the generated C
raises, so a change of the templates cannot turn the fault tests vacuous.
"""

from __future__ import annotations

import re
from pathlib import Path

from rftc.designer.codegen import generate_files
from rftc.designer.design import Design
from rftc.verification.harness.files import write_tree


def _sub_once(pattern: str, repl, text: str, flags: int = 0) -> str:
    new, count = re.subn(pattern, repl, text, count=1, flags=flags)
    if count != 1:
        raise AssertionError(f"mutation pattern not found in the generated C: {pattern}")
    return new


def scale_constant(text: str, macro: str, factor: float) -> str:
    """``#define MACRO ((x_real)V)`` → V·factor."""
    pattern = rf"(#define {macro} \(\(\w+_real\))([^)f]+)(f?)\)"
    return _sub_once(pattern, lambda m: f"{m.group(1)}{float(m.group(2)) * factor!r}{m.group(3)})", text)


def flip_observer_sign(text: str, prefix: str, k: int) -> str:
    """Equation k (1-based): ``+ L_k * g`` → ``- L_k * g``."""
    macro = f"{prefix.upper()}_L{k}_"
    return _sub_once(rf"(dx\[{k - 1}\] = .*?)(\+ )?({macro} \* [eg];)", lambda m: f"{m.group(1)}{'- ' if m.group(2) else '-'}{m.group(3)}", text)


def observe_before_law(text: str, prefix: str) -> str:
    """In the step: advance the observer (with the last u) before computing u_k."""
    # the observer's y is ``seen`` where an innovation limit may replace it
    pattern = rf"u = ({prefix}_law_?\([^;]*\));(\n\s*)(.*?)({prefix}_observe_?)\(s, (y|seen), u\);"
    return _sub_once(pattern, lambda m: f"{m.group(4)}(s, {m.group(5)}, s->u);{m.group(2)}u = {m.group(1)};{m.group(2)}{m.group(3)}", text, flags=re.S)


def drop_power_factor(text: str) -> str:
    """Remove one ``g *= t``: the next observer equation gets the previous power."""
    return _sub_once(r"\n\s*g \*= t;[^\n]*", "", text)


def fewer_newton_iterations(text: str) -> str:
    """The implicit solve's fixed Newton count, one lower."""
    return _sub_once(r"for \(i = 0; i < (\d+); \+\+i\)", lambda m: f"for (i = 0; i < {int(m.group(1)) - 1}; ++i)", text)


def law_before_observe(text: str, prefix: str) -> str:
    """In a current-order step: compute u_k from the estimate before correcting it with y_k
    (the predictor order), then advance the observer with u_k."""
    pattern = rf"({prefix}_observe_)\(s, (y|seen), s->u\);(\n\s*)u = ({prefix}_law_\(s->xhat, r\));"
    text = _sub_once(pattern, lambda m: f"u = {m.group(4)};{m.group(3)}{m.group(1)}(s, {m.group(2)}, u);", text)
    return text


def gate_passes_outlier(text: str, prefix: str) -> str:
    """The innovation limit counts and flags an outlier but gives the observer the outlier."""
    return _sub_once(r"seen = s->xhat\[0\];", "seen = y;", text)


def gate_never_restarts(text: str, prefix: str) -> str:
    """``max_rejects`` outliers in a row: the restart left out, the outlier rejected for good."""
    return _sub_once(r"if \(s->rejects >= (\d+)\)", lambda m: f"if (s->rejects >= {m.group(1)} && 0)", text)


#: Faults of the innovation limit's path (fault 3): caught by verify's planted outliers
GATE_MUTATIONS = {"gate_passes_outlier": gate_passes_outlier, "gate_never_restarts": gate_never_restarts}


MUTATIONS = {
    "gain_l1_1e-6": lambda t, p: scale_constant(t, f"{p.upper()}_L1_", 1 + 1e-6),
    "gain_c1_1e-6": lambda t, p: scale_constant(t, f"{p.upper()}_C1_", 1 + 1e-6),
    "sign_eq3": lambda t, p: flip_observer_sign(t, p, 3),
    "observe_before_law": observe_before_law,
    "power_rho1": lambda t, p: scale_constant(t, f"{p.upper()}_RHO1_", 13 / 12),
    "power_missing_factor": lambda t, p: drop_power_factor(t),
}


#: Faults of the implicit scheme's C (``codegen.scheme = "implicit"``).
IMPLICIT_MUTATIONS = {
    "newton_one_fewer": lambda t, p: fewer_newton_iterations(t),
    "implicit_a2_1e-6": lambda t, p: scale_constant(t, f"{p.upper()}_TS_A2_", 1 + 1e-6),
    "law_before_observe": law_before_observe,
}


def at_step_entry(text: str, prefix: str, statement: str) -> str:
    """``statement`` first in ``<prefix>_step``'s body (with <stdlib.h> included)."""
    text = _sub_once(r"#include <math.h>\n", "#include <math.h>\n#include <stdlib.h>\n", text)
    return _sub_once(rf"({prefix}_real {prefix}_step\([^)]*\)\n\{{\n)", lambda m: f"{m.group(1)}    {statement}\n", text)


def constructor(text: str, body: str) -> str:
    """A function the loader runs when the shared object is loaded, before any call."""
    return text + f"\n#include <stdio.h>\n#include <stdlib.h>\n__attribute__((constructor)) static void rftc_test_planted(void) {{ {body} }}\n"


#: C that takes down the process running it, rather than computing a wrong u: what
#: ``rftc verify`` must survive (it runs the C in a child process, ``verification/harness/child.py``).
CRASHES = {
    "null_write": lambda t, p: at_step_entry(t, p, "*(volatile int *)0 = 0;"),
    "abort": lambda t, p: at_step_entry(t, p, "abort();"),
    "endless_loop": lambda t, p: at_step_entry(t, p, "for (;;) {}"),
    "exit": lambda t, p: at_step_entry(t, p, "exit(3);"),
    "abort_on_load": lambda t, p: constructor(t, "abort();"),
}


def write_mutant(design: Design, out_dir: Path, mutation: str | None) -> Path:
    """The generated files of ``design`` in ``out_dir``, with ``mutation`` applied to NAME.c."""
    files = generate_files(design)
    source = f"{design.name}.c"
    if mutation is not None:
        mutated = (MUTATIONS | IMPLICIT_MUTATIONS | CRASHES | GATE_MUTATIONS)[mutation](files[source], design.name)
        assert mutated != files[source]
        files[source] = mutated
    write_tree(out_dir, files)
    return out_dir
