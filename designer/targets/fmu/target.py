"""The FMU target: the C99 controller wrapped as an FMI 2.0 Co-Simulation FMU.

This module renders the FMU's text: ``modelDescription.xml`` and ``sources/`` (the
controller and ``NAME_fmi2.c``, the fmi2 functions). Compiling the binary for this
platform and packing the zip are the application's job (``rftc.output.fmu_package``).

What the FMU does (DESIGN.md §8): inputs y, r, r_d1..r_d{n} (discrete Reals, held between
communication points); outputs u, the estimates x̂ and fault/faults, which are
``NAME_state`` after the last sample (u is the u applied over the step just taken);
the gains, powers, ψ0 and Ts are fixed parameters whose values are compiled in. Every
sample instant t0 + k·Ts in [t, t + h) of ``fmi2DoStep(t, h)`` is one ``NAME_step``
with the inputs set before the call, so a master stepping by Ts sees the C's sequence.
The wrapper defines the FMI 2.0 types itself, so building it needs no FMI headers;
compiled with ``-DRFTC_FMI2_OFFICIAL_HEADERS`` it includes ``fmi2Functions.h`` instead
(the tests do, against FMPy's copy, to check every signature).
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace
from fractions import Fraction
from xml.sax.saxutils import quoteattr

from rftc.designer.design import Design
from rftc.designer.joints import JointsDesign
from rftc.designer.numbers import format_fraction as ff
from rftc.designer.targets import JointTarget, Target
from rftc.designer.targets.c99 import joints as c99_joints
from rftc.designer.targets.c99.printer import SCALARS, C99Printer
from rftc.designer.targets.c99.target import STATE_LAYOUT, STRICT_CFLAGS, render_context
from rftc.designer.templating import environment, render
from rftc.designer.tunable import c_name

#: What an FMI 2.0 FMU names this platform's binaries folder, and the library suffix
#: (only the platform the tests run on: another needs ``fmpy compile`` on it).
PLATFORM, LIBRARY_SUFFIX = "linux64", ".so"

#: Templates whose text decides the FMU's behaviour: the GUID hashes them with the C.
_WRAPPER_TEMPLATES = ("fmu/fmi2.c.jinja", "fmu/model_description.xml.jinja")


@dataclass(frozen=True)
class Variable:
    """One ScalarVariable; ``get``/``set`` are the C the wrapper reads/writes it with."""

    name: str
    vr: int
    kind: str  # "Real" or "Integer"
    causality: str
    variability: str
    initial: str
    start: str
    description: str
    get: str
    set: str  # "input j", "fixed j" or "" (not settable)
    literal: str = ""  # a fixed parameter's C literal, as the controller has it
    depends: str = ""  # 1-based indices of the initial unknown's dependencies
    unit: str = ""  # a unit of UNITS, or "" (the plant's units are the rig's, unknown here)

    @property
    def attributes(self) -> str:
        """The XML attributes, quoted."""
        parts = [f"name={quoteattr(self.name)}", f'valueReference="{self.vr}"', f"description={quoteattr(self.description)}"]
        parts += [f'causality="{self.causality}"', f'variability="{self.variability}"']
        if self.initial:
            parts.append(f'initial="{self.initial}"')
        return " ".join(parts)

    @property
    def type_attributes(self) -> str:
        """The attributes of the Real/Integer element: start and unit."""
        parts = ([f'start="{self.start}"'] if self.start else []) + ([f"unit={quoteattr(self.unit)}"] if self.unit else [])
        return "".join(f" {p}" for p in parts)


#: The FMU's unit definitions: name -> exponents of the SI base units (FMI 2.0 BaseUnit).
UNITS = {"s": {"s": 1}, "rad/s": {"rad": 1, "s": -1}}


def _double(value: float) -> str:
    return format(value, ".17g")


def variables(design: Design) -> list[Variable]:
    """Every ScalarVariable of the FMU in modelDescription order (value reference = index)."""
    pr = C99Printer(design)
    n, spec = design.n, design.spec
    out: list[Variable] = []

    def add(
        name: str, kind: str, causality: str, variability: str, initial: str, start: str, doc: str, get: str, set_: str = "", literal: str = "", unit: str = ""
    ) -> None:
        out.append(Variable(name, len(out), kind, causality, variability, initial, start, doc, get, set_, literal, unit=unit))

    add("y", "Real", "input", "discrete", "", "0", "measurement y, sampled at each sample instant", "c->d.in[0]", "input 0")
    for i in range(n + 1):
        name = "r" if i == 0 else f"r_d{i}"
        what = "reference r" if i == 0 else f"derivative {i} of the reference, r^({i})"
        add(name, "Real", "input", "discrete", "", "0", what, f"c->d.in[{i + 1}]", f"input {i + 1}")
    add("u", "Real", "output", "discrete", "calculated", "", "the u applied from the last sample on (0 before the first)", "(fmi2Real)c->d.s.u")
    names = [f"x_hat_{i}" for i in range(n)] + [f"xi_hat_{j}" for j in range(design.m)]
    for j, name in enumerate(names):
        what = f"estimate of y^({j})" if j < n else f"estimate of the lumped disturbance's derivative {j - n}"
        add(name, "Real", "output", "discrete", "calculated", "", f"{what} after the last sample", f"(fmi2Real)c->d.s.xhat[{j}]")
    tuned = {p.split(".")[0] for p in spec.codegen.tunable}
    fixed: list[tuple[str, Fraction, str]] = [("Ts", spec.ts, "sampling period, s"), ("psi0", spec.psi0, "nominal input gain")]
    # a gain a tunable parameter recomputes is a calculated parameter read from the state (it
    # follows fmi2SetReal of the parameter); the others are fixed, compiled in
    gains = [("controller", f"c_{i}", v, f"controller gain c_{i}", f"c->d.s.c[{i - 1}]") for i, v in enumerate(design.c, 1)]
    fixed += [(name, v, what) for section, name, v, what, _ in gains if section not in tuned]
    fixed += [(f"rho_{i}", v, f"controller power rho_{i}") for i, v in enumerate(design.rho, 1)]
    observer_gains = [("observer", f"l_{k}", v, f"observer gain l_{k}", f"c->d.s.ell[{k - 1}]") for k, v in enumerate(design.ell, 1)]
    gains += observer_gains
    fixed += [(name, v, what) for section, name, v, what, _ in observer_gains if section not in tuned]
    fixed.append(("iota", spec.observer.iota, "observer power step iota: equation k has power k*iota + 1"))
    for key in ("u_min", "u_max"):
        bound = getattr(spec.controller, key)
        if bound is not None:
            fixed.append((key, bound, f"saturation bound {key}"))
    for j, (name, value, what) in enumerate(fixed):
        # the value the C computes with: the scalar type's literal, read back as a double
        literal = pr.literal(value, name)
        doc = f"{what} = {ff(value)} exactly; compiled into the controller (regenerate to change it)"
        unit = "s" if name == "Ts" else ""
        add(name, "Real", "parameter", "fixed", "exact", _double(float(literal.rstrip("f"))), doc, f"(fmi2Real)RFTC_FIXED_[{j}]", f"fixed {j}", literal, unit)
    for section, name, v, what, state in gains:
        if section in tuned:
            doc = f"{what} in use: {ff(v)} at start; recomputed from the {section}'s tunable parameters"
            add(name, "Real", "calculatedParameter", "tunable", "calculated", "", doc, f"(fmi2Real){state}")
    chars = {"observer": spec.observer.poles, "controller": spec.controller.poles}
    for j, parameter in enumerate(spec.codegen.tunable):
        # codegen.tunable: an FMI tunable parameter, set through the C's own setter (which refuses
        # values outside the certified set and keeps the gains, as the C library does)
        section, key = parameter.split(".")
        value = getattr(chars[section], key)
        doc = f"{parameter} = {ff(value)} at start; tunable: each new value recomputes the {section}'s gains from their formulas (> 0, finite)"
        unit = "rad/s" if key == "bandwidth" else ""
        add(
            c_name(parameter),
            "Real",
            "parameter",
            "tunable",
            "exact",
            _double(float(value)),
            doc,
            f"(fmi2Real)c->d.s.param[{j}]",
            f"tunable {c_name(parameter)}",
            unit=unit,
        )
    y_index = "1"
    add(
        "fault",
        "Integer",
        "output",
        "discrete",
        "calculated",
        "",
        "0 after a good sample, 1 after a non-finite y or r, 2 after a restart of the estimate from y, 3 after a y the innovation limit rejected",
        "(fmi2Integer)c->d.s.fault",
    )
    add("faults", "Integer", "output", "discrete", "calculated", "", "faulty samples since initialization (saturates at 2^31 - 1)", "rftc_faults_(c)")
    # after initialization x̂_0 = y and fault flags a non-finite y; nothing else depends on an
    # input; a calculated gain depends on its section's tunable parameters (1-based indices)
    by_section = {s: " ".join(str(i) for i, v in enumerate(out, 1) if v.set.startswith(f"tunable {s}_")) for s in tuned}
    section_of = {name: section for section, name, *_ in gains}
    return [
        replace(v, depends=y_index)
        if v.name in ("x_hat_0", "fault")
        else replace(v, depends=by_section[section_of[v.name]])
        if v.causality == "calculatedParameter"
        else v
        for v in out
    ]


def _guid(design: Design, context: Mapping[str, object]) -> str:
    """A GUID that changes with the controller's C and the wrapper's templates, and nothing else."""
    digest = hashlib.sha256()
    for tpl in ("controller.h.jinja", "controller.c.jinja"):
        digest.update(render(f"c99/{tpl}", template=tpl, **context).encode())
    loader = environment().loader
    assert loader is not None
    for name in _WRAPPER_TEMPLATES:
        digest.update(loader.get_source(environment(), name)[0].encode())
    h = digest.hexdigest()
    return f"{{{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}}}"


def _context(design: Design) -> Mapping[str, object]:
    base = asdict(render_context(design))
    found = variables(design)
    return {
        **base,
        "guid": _guid(design, base),
        "variables": found,
        "reals": [v for v in found if v.kind == "Real"],
        "integers": [v for v in found if v.kind == "Integer"],
        "outputs": [(i, v) for i, v in enumerate(found, 1) if v.causality == "output"],
        "initial_unknowns": [(i, v) for i, v in enumerate(found, 1) if v.causality in ("output", "calculatedParameter")],
        "fixed": [v for v in found if v.causality == "parameter" and v.variability == "fixed"],
        "units": [(unit, " ".join(f'{k}="{e}"' for k, e in UNITS[unit].items())) for unit in UNITS if any(v.unit == unit for v in found)],
        "inputs": design.n + 2,
        "ts_double": _double(float(design.spec.ts)),
        "ts_c": f"{float(design.spec.ts)!r}",
        "description": quoteattr(f"{base['kind']}, n = {design.n}, m = {design.m}, Ts = {ff(design.spec.ts)} s, {base['ctype']}; generated by rftc"),
        "state_members": [f.name for f in STATE_LAYOUT],
        "multi_joint": False,
    }


TARGET = Target(
    name="fmu",
    templates="fmu",
    artifacts=(
        ("model_description.xml.jinja", "modelDescription.xml"),
        ("controller.h.jinja", "sources/{name}.h"),
        ("controller.c.jinja", "sources/{name}.c"),
        ("fmi2.c.jinja", "sources/{name}_fmi2.c"),
    ),
    context=_context,
    printer=C99Printer,
    strict_flags=STRICT_CFLAGS,
    state_layout=STATE_LAYOUT,
)


# ---- J joints (plant.joints): the multi-joint C99 behind the same wrapper ----------------


def joint_variables(design: JointsDesign) -> list[Variable]:
    """Every ScalarVariable of a multi-joint FMU: y_<j>, r_<j>, r_<j>_d<i> in; tau_<j> and
    each joint's estimates j<j>_x_hat_<i>, j<j>_xi_hat_<i> out; each joint's gains, powers and
    bounds (j<j>_c_1, …) as fixed parameters, or with ``codegen.tunable`` its tunable
    parameters (j<j>_observer_bandwidth, …) and the gains they recompute as calculated ones."""
    n, first = design.n, design.joints[0].spec
    out: list[Variable] = []

    def add(
        name: str, kind: str, causality: str, variability: str, initial: str, start: str, doc: str, get: str, set_: str = "", literal: str = "", unit: str = ""
    ) -> None:
        out.append(Variable(name, len(out), kind, causality, variability, initial, start, doc, get, set_, literal, unit=unit))

    big_j = design.J
    for j in range(big_j):
        add(f"y_{j}", "Real", "input", "discrete", "", "0", f"measurement y of joint {j}, sampled at each sample instant", f"c->d.in[{j}]", f"input {j}")
    for j in range(big_j):
        for i in range(n + 1):
            name = f"r_{j}" if i == 0 else f"r_{j}_d{i}"
            what = f"reference r of joint {j}" if i == 0 else f"derivative {i} of joint {j}'s reference, r^({i})"
            at = big_j + j * (n + 1) + i
            add(name, "Real", "input", "discrete", "", "0", what, f"c->d.in[{at}]", f"input {at}")
    for j in range(big_j):
        add(
            f"tau_{j}",
            "Real",
            "output",
            "discrete",
            "calculated",
            "",
            f"the torque of joint {j} applied from the last sample on (0 before the first)",
            f"(fmi2Real)c->d.s.u[{j}]",
        )
    offset = 0
    for j, d in enumerate(design.joints):
        names = [f"j{j}_x_hat_{i}" for i in range(n)] + [f"j{j}_xi_hat_{i}" for i in range(d.m)]
        for i, name in enumerate(names):
            add(
                name,
                "Real",
                "output",
                "discrete",
                "calculated",
                "",
                f"joint {j}'s estimate {name[len(f'j{j}_') :]} after the last sample",
                f"(fmi2Real)c->d.s.xhat[{offset + i}]",
            )
        offset += d.N
    tuned = {p.split(".")[0] for p in first.codegen.tunable}
    fixed: list[tuple[str, Fraction, str, str]] = [("Ts", first.ts, "sampling period, s", "sampling.period")]
    calculated: list[tuple[str, Fraction, str, str, str]] = []
    offset = 0
    for j, d in enumerate(design.joints):
        spec = d.spec
        gains = [("controller", f"j{j}_c_{i}", v, f"joint {j}'s controller gain c_{i}", f"c->d.s.c[{j * n + i - 1}]") for i, v in enumerate(d.c, 1)]
        gains += [("observer", f"j{j}_l_{k}", v, f"joint {j}'s observer gain l_{k}", f"c->d.s.ell[{offset + k - 1}]") for k, v in enumerate(d.ell, 1)]
        fixed += [(name, v, what, name) for section, name, v, what, _ in gains if section not in tuned]
        calculated += [(name, v, what, section, state) for section, name, v, what, state in gains if section in tuned]
        fixed += [(f"j{j}_rho_{i}", v, f"joint {j}'s controller power rho_{i}", "rho") for i, v in enumerate(d.rho, 1)]
        fixed.append((f"j{j}_iota", spec.observer.iota, f"joint {j}'s observer power step iota", "observer.iota"))
        for key in ("u_min", "u_max"):
            bound = getattr(spec.controller, key)
            if bound is not None:
                fixed.append((f"j{j}_{key}", bound, f"joint {j}'s torque bound {key}", f"controller.{key}"))
        offset += d.N
    if design.spec.inertia.matrix is not None:
        for a, row in enumerate(design.spec.inertia.matrix):
            fixed += [(f"M0_{a}_{b}", v, f"nominal inertia M0[{a}][{b}]", "plant.inertia") for b, v in enumerate(row)]
    sc = SCALARS[first.codegen.scalar]
    for k, (name, value, what, field) in enumerate(fixed):
        literal = sc.literal(value, field)
        doc = f"{what} = {ff(value)} exactly; compiled into the controller (regenerate to change it)"
        add(
            name,
            "Real",
            "parameter",
            "fixed",
            "exact",
            _double(float(literal.rstrip("f"))),
            doc,
            f"(fmi2Real)RFTC_FIXED_[{k}]",
            f"fixed {k}",
            literal,
            "s" if name == "Ts" else "",
        )
    for name, value, what, section, state in calculated:
        doc = f"{what} in use: {ff(value)} at start; recomputed from joint {name.split('_')[0][1:]}'s {section} tunable parameters"
        add(name, "Real", "calculatedParameter", "tunable", "calculated", "", doc, f"(fmi2Real){state}")
    big_p = len(first.codegen.tunable)
    for j, d in enumerate(design.joints):
        chars = {"observer": d.spec.observer.poles, "controller": d.spec.controller.poles}
        for i, parameter in enumerate(first.codegen.tunable):
            section, key = parameter.split(".")
            value = getattr(chars[section], key)
            doc = f"joint {j}'s {parameter} = {ff(value)} at start; tunable: each new value recomputes joint {j}'s {section} gains (> 0, finite)"
            add(
                f"j{j}_{c_name(parameter)}",
                "Real",
                "parameter",
                "tunable",
                "exact",
                _double(float(value)),
                doc,
                f"(fmi2Real)c->d.s.param[{j * big_p + i}]",
                f"tunable j{j}_{c_name(parameter)}",
                unit="rad/s" if key == "bandwidth" else "",
            )
    add(
        "fault",
        "Integer",
        "output",
        "discrete",
        "calculated",
        "",
        "0 after a good sample, 1 after a non-finite y or r, 2 after a restart of the estimates from y, 3 after a y an innovation limit rejected",
        "(fmi2Integer)c->d.s.fault",
    )
    add("faults", "Integer", "output", "discrete", "calculated", "", "faulty samples since initialization (saturates at 2^31 - 1)", "rftc_faults_(c)")
    # after initialization joint j's x̂_0 = y_j and fault flags a non-finite y; a calculated
    # gain depends on its joint's tunable parameters of its section (1-based indices)
    index = {v.name: i for i, v in enumerate(out, 1)}
    ys = " ".join(str(index[f"y_{j}"]) for j in range(big_j))

    def depends(v: Variable) -> Variable:
        if v.name == "fault":
            return replace(v, depends=ys)
        found = re.fullmatch(r"j(\d+)_x_hat_0", v.name)
        if found:
            return replace(v, depends=str(index[f"y_{found.group(1)}"]))
        if v.causality == "calculatedParameter":
            j, section = v.name.split("_")[0], "observer" if v.name.split("_")[1] == "l" else "controller"
            return replace(v, depends=" ".join(str(index[f"{j}_{c_name(p)}"]) for p in first.codegen.tunable if p.startswith(f"{section}.")))
        return v

    return [depends(v) for v in out]


def _joints_guid(design: JointsDesign, context: Mapping[str, object]) -> str:
    """:func:`_guid` of a multi-joint FMU: the multi-joint C and the wrapper's templates."""
    digest = hashlib.sha256()
    for tpl in ("joints.h.jinja", "joints.c.jinja"):
        digest.update(render(f"c99/{tpl}", template=tpl, **context).encode())
    loader = environment().loader
    assert loader is not None
    for name in _WRAPPER_TEMPLATES:
        digest.update(loader.get_source(environment(), name)[0].encode())
    h = digest.hexdigest()
    return f"{{{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}}}"


def _joints_context(design: JointsDesign) -> Mapping[str, object]:
    base = dict(c99_joints.render_context(design))
    found = joint_variables(design)
    first = design.joints[0].spec
    return {
        **base,
        "multi_joint": True,
        "guid": _joints_guid(design, base),
        "variables": found,
        "reals": [v for v in found if v.kind == "Real"],
        "integers": [v for v in found if v.kind == "Integer"],
        "outputs": [(i, v) for i, v in enumerate(found, 1) if v.causality == "output"],
        "initial_unknowns": [(i, v) for i, v in enumerate(found, 1) if v.causality in ("output", "calculatedParameter")],
        "fixed": [v for v in found if v.causality == "parameter" and v.variability == "fixed"],
        "units": [(unit, " ".join(f'{k}="{e}"' for k, e in UNITS[unit].items())) for unit in UNITS if any(v.unit == unit for v in found)],
        "inputs": design.J * (design.n + 2),
        "ts_double": _double(float(first.ts)),
        "ts_c": f"{float(first.ts)!r}",
        "description": quoteattr(f"{design.J} joints, {base['kind']}, n = {design.n}, Ts = {ff(first.ts)} s, {base['ctype']}; generated by rftc"),
    }


#: the FMU's form for J joints (``rftc.designer.targets.get_joint_target``)
JOINT_TARGETS = (
    JointTarget(
        "fmu",
        "fmu",
        (
            ("model_description.xml.jinja", "modelDescription.xml"),
            ("joints.h.jinja", "sources/{name}.h"),
            ("joints.c.jinja", "sources/{name}.c"),
            ("fmi2.c.jinja", "sources/{name}_fmi2.c"),
        ),
        _joints_context,
    ),
)
