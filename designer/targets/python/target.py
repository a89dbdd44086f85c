"""The Python target: the C99 controller plus ``NAME.py``, a ctypes binding with numpy I/O.

The module compiles ``NAME.c`` on first use (``cc``, or ``$CC``) into a shared library
next to itself, keyed by a hash of the sources and flags, and loads it with ctypes; it
needs numpy and a C compiler, never rftc. ``Controller.run`` hands K samples to
``NAME_run`` in one call, so the Python cost is paid once per batch, not per sample
(bench/python_binding.py measures both paths). ctypes rather than a compiled extension
(cffi's API mode, nanobind): it needs no Python headers and no build step of its own,
and the batch path makes the per-call cost immaterial for simulation.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from dataclasses import asdict

from rftc.designer.design import Design
from rftc.designer.errors import SpecError
from rftc.designer.joints import JointsDesign
from rftc.designer.targets import JointTarget, StateField, Target
from rftc.designer.targets.c99 import joints as c99_joints
from rftc.designer.targets.c99.printer import C99Printer
from rftc.designer.targets.c99.target import STATE_LAYOUT, STRICT_CFLAGS, render_context, state_layout

#: ctypes spelling of the C types ``STATE_LAYOUT`` uses ("real" is the design's scalar)
_CTYPES = {"real": "_REAL", "unsigned long": "ctypes.c_ulong", "int": "ctypes.c_int"}


def state_fields(layout: tuple[StateField, ...] = STATE_LAYOUT, np: int = 0) -> list[tuple[str, str]]:
    """(member, ctypes type expression) of ``NAME_state``, in declaration order.

    Examples
    --------
    >>> state_fields()[:2]
    [('xhat', '_REAL * NX'), ('u', '_REAL')]
    """
    # the module defines N and NX; a tunable build's parameter count is spelled as its number
    return [(f.name, _CTYPES[f.ctype] + ("" if f.length is None else f" * {np if f.length == 'NP' else f.length}")) for f in layout]


def check_module_name(name: str) -> None:
    """SpecError when ``NAME.py`` would shadow a module it imports, or any of the standard library.

    Examples
    --------
    >>> check_module_name("paper")
    >>> check_module_name("ctypes")
    Traceback (most recent call last):
    ...
    rftc.designer.errors.SpecError: name: must not be the name of a Python module (the python target writes ctypes.py, which would shadow it), got ctypes
    """
    if name in sys.stdlib_module_names or name == "numpy":
        raise SpecError("name", f"must not be the name of a Python module (the python target writes {name}.py, which would shadow it)", name)


def _context(design: Design) -> Mapping[str, object]:
    check_module_name(design.name)
    single = design.spec.codegen.scalar == "float"
    return {
        **asdict(render_context(design)),
        "state_fields": state_fields(state_layout(bool(design.spec.codegen.tunable)), len(design.spec.codegen.tunable)),
        "real_ctype": "ctypes.c_float" if single else "ctypes.c_double",
        "dtype": "np.float32" if single else "np.float64",
        "ts_python": repr(float(design.spec.ts)),
        "r_targets": ", ".join(f"b[{i}]" for i in range(design.n + 1)),
        "tunable": repr(design.spec.codegen.tunable) if design.spec.codegen.tunable else "",
    }


TARGET = Target(
    name="python",
    templates="python",
    artifacts=(
        ("controller.h.jinja", "{name}.h"),
        ("controller.c.jinja", "{name}.c"),
        ("module.py.jinja", "{name}.py"),
    ),
    context=_context,
    printer=C99Printer,
    strict_flags=STRICT_CFLAGS,
    state_layout=STATE_LAYOUT,
)


def _joints_context(design: JointsDesign) -> Mapping[str, object]:
    check_module_name(design.name)
    first = design.joints[0].spec
    single = first.codegen.scalar == "float"
    sizes = c99_joints.state_sizes(design)
    fields = [(f.name, _CTYPES[f.ctype] + ("" if f.length is None else f" * {sizes[f.length]}")) for f in c99_joints.joints_state_layout(design)]
    blocks, at = [], 0
    for j, d in enumerate(design.joints):
        blocks.append(f"joint {j} at {at}..{at + d.N - 1}")
        at += d.N
    return {
        **c99_joints.render_context(design),
        "state_fields": fields,
        "real_ctype": "ctypes.c_float" if single else "ctypes.c_double",
        "dtype": "np.float32" if single else "np.float64",
        "ts_python": repr(float(first.ts)),
        "blocks": ", ".join(blocks),
        "tunable": repr(first.codegen.tunable) if first.codegen.tunable else "",
    }


#: the python target's form for J joints: the multi-joint C99 and a module around it
JOINT_TARGETS = (
    JointTarget(
        "python",
        "python",
        (("joints.h.jinja", "{name}.h"), ("joints.c.jinja", "{name}.c"), ("joints_module.py.jinja", "{name}.py")),
        _joints_context,
    ),
)
