"""The C99 target: a standalone controller (NAME.h, NAME.c), an example, a Makefile, a CMakeLists.txt.

The step follows DESIGN.md §3 in the scheme's sample order (``rftc.designer.schemes``).
Predictor (explicit schemes): u_k from x̂_k, saturation, then the observer advanced with
the applied u_k and y_k held. Current (implicit): the observer advanced to x̂_k with y_k
and the last applied u_{k−1}, then u_k from x̂_k and saturation.
Every C expression is printed by :class:`~rftc.designer.targets.c99.printer.C99Printer`;
this module gathers them, with the design's numbers, into the render context that the
templates in ``templates/c99/`` loop over.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass

from rftc.designer.design import Design
from rftc.designer.numbers import format_fraction as ff
from rftc.designer.schemes import TS, get_scheme
from rftc.designer.targets import BANNER_MARK, StateField, Target
from rftc.designer.targets.c99.printer import POW_ACCURACY, SCALARS, C99Printer, SolveFunction
from rftc.designer.targets.c99.tunable import TUNABLE_OFF, TunableC

#: Warnings beyond -Wall -Wextra -Wpedantic that embedded users turn on: every generated C
#: file (controller, example, wrappers; double and float) is written to pass them too.
EXTRA_WARNINGS = ("-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Wstrict-prototypes", "-Wmissing-prototypes")
#: The flags the generated C is written for; the test suite compiles with exactly these.
STRICT_CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", *EXTRA_WARNINGS, "-Werror", "-O2")

#: ``NAME_state``, member by member: the header declares it from this list and
#: ``rftc.verification.harness.build`` mirrors it in ctypes from this list.
STATE_LAYOUT = (
    StateField("xhat", "real", "NX", "x^_0..x^_{n-1}, xi^_0..xi^_{m-1}"),
    StateField("u", "real", None, "last applied input (0 after init)"),
    StateField("faults", "unsigned long", None, "faulty samples since init (fault != 0)"),
    StateField("fault", "int", None, "the last sample: 0 good, 1 non-finite y or r, 2 restarted, 3 y rejected"),
    StateField("rejects", "int", None, "samples the innovation limit rejected in a row"),
    StateField("xhat0_lo", "real", None, "float builds: x^_0 = xhat[0] + xhat0_lo exactly; 0 in double"),
)
#: the members a ``codegen.tunable`` build appends (after the fixed ones, whose offsets stay)
TUNABLE_LAYOUT = (
    StateField("ell", "real", "NX", "l_1..l_N, the observer gains in use"),
    StateField("c", "real", "N", "c_1..c_n, the controller gains in use"),
    StateField("param", "real", "NP", "the tunable parameters' values, as codegen.tunable lists them"),
)


def state_layout(tunable: bool) -> tuple[StateField, ...]:
    """The members of ``NAME_state``: with the gains and parameters when ``tunable``."""
    return STATE_LAYOUT + TUNABLE_LAYOUT if tunable else STATE_LAYOUT


@dataclass(frozen=True)
class Row:
    """One line of the header's table of design numbers."""

    symbol: str
    exact: str
    value: str


@dataclass(frozen=True)
class RenderContext:
    """Strings, ints and lists only: what the templates may see."""

    name: str
    upper: str
    n: int
    m: int
    nx: int
    xi_degree: int
    xhat_names: str
    state_lines: list[str]
    ctype: str
    scheme: str
    kind: str
    spec_sha256: str
    banner_mark: str
    ts: str
    ts_exact: str
    constants: list[tuple[str, str]]
    rhs_lines: list[str]
    law_lines: list[str]
    finite_test: str
    estimate_test: str
    law_param: str
    law_arg: str
    gate_test: str
    innovation_limit: str
    max_rejects: int
    math_lines: list[str]
    update_lines: list[str]
    solve_functions: list[SolveFunction]
    law_after_observe: bool
    zero: str
    cost_note: str
    math_functions: str
    rhs_comment: list[str]
    rows: list[Row]
    psi0_exact: str
    saturation: str
    example_psi: str
    tune: TunableC


def _state_lines(design: Design) -> list[str]:
    """The members of ``NAME_state``, their comments aligned one column past the longest."""
    upper = design.name.upper()
    decls = []
    layout = state_layout(bool(design.spec.codegen.tunable))
    for f in layout:
        ctype = f"{design.name}_real" if f.ctype == "real" else f.ctype
        decls.append(f"{ctype} {f.name}{'' if f.length is None else f'[{upper}_{f.length}]'};")
    width = max(map(len, decls))
    return [f"{d.ljust(width)} /* {f.doc} */" for d, f in zip(decls, layout)]


def _constants(design: Design, pr: C99Printer) -> list[tuple[str, str]]:
    spec = design.spec
    out = [
        (pr.constant("PSI0"), pr.literal(spec.psi0, "plant.input_gain")),
        (pr.constant("INV_PSI0"), pr.literal(1 / spec.psi0, "1/plant.input_gain")),
    ]
    scheme = get_scheme(spec.codegen.scheme)
    out.append((pr.constant(TS), pr.literal(spec.ts, "sampling.period")))
    out += [(pr.constant(c.key), pr.literal(spec.ts * c.factor, c.what)) for c in scheme.constants]
    if spec.observer.iota != 0 and scheme.evaluations:
        out.append((pr.constant("IOTA"), pr.literal(spec.observer.iota, "observer.iota")))
    out += [(pr.constant(f"L{k}"), pr.literal(v, f"the observer gain l_{k}")) for k, v in enumerate(design.ell, 1)]
    out += [(pr.constant(f"C{i}"), pr.literal(v, f"the controller gain c_{i}")) for i, v in enumerate(design.c, 1)]
    out += [(pr.constant(f"RHO{i}"), pr.literal(v, f"rho_{i}")) for i, v in enumerate(design.rho, 1) if v != 1]
    for key in ("u_min", "u_max"):
        bound = getattr(spec.controller, key)
        if bound is not None:
            out.append((pr.constant(key.upper()), pr.literal(bound, f"controller.{key}")))
    if spec.observer.innovation_limit is not None:
        out.append((pr.constant("INNOVATION_LIMIT"), pr.literal(spec.observer.innovation_limit, "observer.innovation_limit")))
    return out + pr.solve_constants(scheme)


def _rows(design: Design) -> list[Row]:
    spec = design.spec
    rows = [Row("psi0", ff(spec.psi0), f"{float(spec.psi0):.17g}"), Row("Ts [s]", ff(spec.ts), f"{float(spec.ts):.17g}")]
    rows += [Row(f"c_{i}", ff(v), f"{float(v):.17g}") for i, v in enumerate(design.c, 1)]
    rows += [Row(f"rho_{i}", ff(v), f"{float(v):.17g}") for i, v in enumerate(design.rho, 1)]
    rows += [Row(f"l_{k}", ff(v), f"{float(v):.17g}") for k, v in enumerate(design.ell, 1)]
    rows += [Row(f"power of eq. {k}", ff(v), f"{float(v):.17g}") for k, v in enumerate(design.varrho, 1)]
    for key in ("u_min", "u_max"):
        bound = getattr(spec.controller, key)
        if bound is not None:
            rows.append(Row(key, ff(bound), f"{float(bound):.17g}"))
    return rows


def pow_calls_per_step(design: Design) -> int:
    """pow calls in one step: one per law power ρ_i ≠ 1, one per observer evaluation (ι ≠ 0).

    Examples
    --------
    >>> from rftc.designer.design import derive
    >>> from rftc.designer.spec.model import load_spec
    >>> pow_calls_per_step(derive(load_spec("examples/paper-manipulator.toml")))
    3
    """
    law = sum(1 for r in design.rho if r != 1)
    evaluations = get_scheme(design.spec.codegen.scheme).evaluations
    return law + (evaluations if design.spec.observer.iota != 0 else 0)


def libm_calls_per_step(design: Design) -> dict[str, int]:
    """pow, log and exp calls in one step: each implicit stage of a finite-time observer
    takes one log and one exp for its Newton start, and no pow.

    Examples
    --------
    >>> import dataclasses
    >>> from rftc.designer.design import derive
    >>> from rftc.designer.spec.model import load_spec
    >>> spec = load_spec("examples/paper-manipulator.toml")
    >>> libm_calls_per_step(derive(dataclasses.replace(spec, codegen=dataclasses.replace(spec.codegen, scheme="implicit"))))
    {'pow': 2, 'log': 1, 'exp': 1}
    """
    solves = len(get_scheme(design.spec.codegen.scheme).solves) if design.spec.observer.iota != 0 else 0
    return {"pow": pow_calls_per_step(design), "log": solves, "exp": solves}


def _cost_note(design: Design, pr: C99Printer) -> str:
    calls = pow_calls_per_step(design)
    how = design.spec.codegen.pow
    note = f"{calls} pow call{'s' if calls != 1 else ''} per step" if how == "libm" else f"{calls} power{'s' if calls != 1 else ''} (exp2 and log2) per step"
    scheme = get_scheme(design.spec.codegen.scheme)
    if scheme.evaluations > 1 and design.spec.observer.iota != 0:
        note += f" ({scheme.title} evaluates the observer {scheme.evaluations} times)"
    libm = libm_calls_per_step(design)
    if libm["log"]:
        iterations = sum(pr.chain_solve(scheme, s.step).iterations for s in scheme.solves)
        note += f", {libm['log']} log and {libm['exp']} exp (the start of the {scheme.title} solve's {iterations} Newton iterations)"
    if how != "libm":
        note += f"; {POW_ACCURACY[how]}"
    return note


def _rhs_comment(design: Design) -> list[str]:
    if design.spec.observer.iota == 0:
        return ["dx = f(x, y, u), eq. (11) with iota = 0 (the linear GPIO, eq. 21):", "every equation k carries l_k*e."]
    return [
        "dx = f(x, y, u), eq. (11). Equation k carries l_k*sig(e)^(k*iota+1), built as",
        "e*t^k with t = |e|^iota by repeated multiplication: one power call for all N terms.",
    ]


def render_context(design: Design) -> RenderContext:
    """Everything the C99 templates print for ``design``."""
    spec = design.spec
    pr = C99Printer(design)
    scheme = get_scheme(spec.codegen.scheme)
    name = design.name
    finite = " + ".join(["y * 0"] + [f"r[{i}] * 0" for i in range(design.n + 1)])
    # current order (the law after the update): the law reads x^_0..x^_{n-1} and xi^_0, so
    # u is non-finite when any of them is; the rest are tested by z*0 (NaN exactly for NaN
    # or inf), added to u so nothing overflows. Predictor order: tested after the update
    # (u was formed from the estimate before it), so every estimate is tested by z*0.
    tested = range(design.n + 1, design.N) if scheme.law_after_observe else range(design.N)
    estimate = " + ".join(["u"] + [f"s->xhat[{j}] * 0" for j in tested])
    limit = spec.observer.innovation_limit
    gate = "" if limit is None else f"{pr.call('fabs', 'y - s->xhat[0]')} > {pr.constant('INNOVATION_LIMIT')}"
    ctrl = spec.controller
    saturation = "none"
    if ctrl.u_min is not None or ctrl.u_max is not None:
        lo = "-inf" if ctrl.u_min is None else ff(ctrl.u_min)
        hi = "+inf" if ctrl.u_max is None else ff(ctrl.u_max)
        saturation = f"[{lo}, {hi}]"
    # printed first: math_lines lists the libm wrappers these lines call
    rhs_lines = pr.rhs_lines() if scheme.evaluations else []
    law_lines, update_lines, solve_functions = pr.law_lines(), pr.update_lines(scheme), pr.solve_functions(scheme)
    return RenderContext(
        name=name,
        upper=name.upper(),
        n=design.n,
        m=design.m,
        nx=design.N,
        xi_degree=design.m - 1,
        xhat_names=", ".join([f"x^_{i}" for i in range(design.n)] + [f"xi^_{j}" for j in range(design.m)]),
        state_lines=_state_lines(design),
        ctype=pr.scalar.ctype,
        scheme=spec.codegen.scheme,
        kind="linear GPIO observer + GPI law (eq. 21)" if design.is_linear else "finite-time FTSO (eq. 11) + FTOF law (eq. 12)",
        spec_sha256=spec.source_sha256 or "none (spec not read from a file)",
        banner_mark=BANNER_MARK,
        ts=pr.literal(spec.ts, "sampling.period"),
        ts_exact=ff(spec.ts),
        constants=_constants(design, pr),
        rhs_lines=rhs_lines,
        law_lines=law_lines,
        finite_test=finite,
        estimate_test=estimate,
        law_param=f", {name}_real x0_lo" if pr.two_float_estimate() else "",
        law_arg=", s->xhat0_lo" if pr.two_float_estimate() else "",
        gate_test=gate,
        innovation_limit="" if limit is None else ff(limit),
        max_rejects=spec.observer.max_rejects,
        math_lines=pr.math_lines(),
        update_lines=update_lines,
        solve_functions=solve_functions,
        law_after_observe=scheme.law_after_observe,
        zero=f"({name}_real)0",
        cost_note=_cost_note(design, pr),
        math_functions=", ".join(pr.libm_functions()),  # after every line is printed, as math_lines
        rhs_comment=_rhs_comment(design),
        rows=_rows(design),
        psi0_exact=ff(spec.psi0),
        saturation=saturation,
        example_psi=SCALARS["double"].literal(spec.psi0, "plant.input_gain"),
        tune=_tunable(design, pr),
    )


def _tunable(design: Design, pr: C99Printer) -> TunableC:
    if not design.spec.codegen.tunable:
        return TUNABLE_OFF
    from rftc.designer.targets.c99.tune import tunable_c  # sympy: only for tunable builds

    return tunable_c(design, pr.literal)


def _context(design: Design) -> Mapping[str, object]:
    return asdict(render_context(design))


TARGET = Target(
    name="c99",
    templates="c99",
    artifacts=(
        ("controller.h.jinja", "{name}.h"),
        ("controller.c.jinja", "{name}.c"),
        ("example_main.c.jinja", "example_main.c"),
        ("makefile.mk.jinja", "Makefile"),
        ("cmakelists.txt.jinja", "CMakeLists.txt"),
    ),
    context=_context,
    printer=C99Printer,
    strict_flags=STRICT_CFLAGS,
    state_layout=STATE_LAYOUT,
)
