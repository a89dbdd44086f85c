"""Benchmarks: cost of a generated step against CasADi's own codegen, and design time.

Run: python bench/step_cost.py [--smoke] [--jobs J]

1. Step cost. For each design (the paper's, its linear GPIO/GPI baseline, and
   finite-time designs of other orders), double and float, each with forward Euler and
   with the implicit scheme, three implementations of the same step (u = law(x̂, r),
   eq. 12, then one forward-Euler step of eq. 11; or, implicit, x̂ by backward Euler
   from y and the last u, then u = law(x̂)) are
   compiled with the same gcc flags into one driver (bench/sources.py):
   (a) rftc's generated C (``NAME_step``), (b) CasADi's ``CodeGenerator`` C of one SX
   Function (xhat, y, r) -> (u, xhat_next) written from the equations
   (bench/casadi_step.py), (c) a naive C with one pow per power term (sources.py).
   Inputs: one tabulated period of a sinusoidal reference and its derivatives, and a
   y that lags it with a little deterministic noise, so every error is nonzero.
   - instructions per step: callgrind with ``--toggle-collect=<step function>``
     (inclusive: libm's pow counts), runs of K1 and K2 steps subtracted and divided
     by K2 − K1, which cancels one-time costs (bench/runner.py). The same difference
     of callgrind's call counts gives the libm pow, log and exp calls per step. Valgrind picks
     libm's implementation for its virtual CPU (here the *_fma variants), so counts
     are of that code path.
   - ns per step: the median of REPS rounds of a clock_gettime-timed loop of K steps,
     the three implementations interleaved in every round, run one driver at a time.
   - checksums (sum |u| + x̂_0 after the timed loop) show the three compute the same.
2. Design time: parse + derive + certify, and render (``generate_files``), median of
   repeats, import time excluded (bench/design_time.py).
3. Simulation throughput: samples/s of the CasADi reference closed loop and of C in
   the loop at 1e4, 1e5, 1e6 samples (bench/sim_throughput.py).

Everything compiled goes to a temporary folder that is removed at the end.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import design_time
import report
import runner
import sim_throughput

from rftc.designer.design import Design, derive
from rftc.designer.spec.model import Spec, load_spec, parse_spec

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "paper-manipulator.toml"
GOAL_RATIO = 0.5  # generated finite-time step ≤ 0.5× CasADi's instructions
GOAL_DESIGN_S = 1.0  # derive + render at N = 20 under 1 s
GOAL_C_LOOP = 1e6  # C-in-the-loop closed loop, samples/s
GOAL_IMPLICIT = 1.6  # implicit step ≤ 1.6× the explicit step's instructions, double
IMPLICIT = " implicit"  # label suffix of the implicit rows


@dataclass(frozen=True)
class Sizes:
    """How much to run: the full benchmark, or the CI smoke test's tiny version."""

    k_low: int
    k_high: int
    time_steps: int
    time_reps: int
    orders: tuple[tuple[int, int], ...]
    design_sizes: tuple[int, ...]
    design_repeat: int
    sim_sizes: tuple[int, ...]
    sim_repeat: int


FULL = Sizes(1024, 3072, 65536, 15, ((1, 1), (3, 4), (4, 6)), tuple(range(4, 21)), 20, (10_000, 100_000, 1_000_000), 3)
SMOKE = Sizes(16, 48, 256, 3, (), (4, 5), 2, (1000,), 1)
SCALARS = ("double", "float")


@dataclass(frozen=True)
class Case:
    """One row of the step tables: a labelled design at one scalar type."""

    label: str
    design: Design

    @property
    def scalar(self) -> str:
        return self.design.spec.codegen.scalar


def order_spec(n: int, m: int) -> Spec:
    """A finite-time design of order (n, m) with the paper's numbers (ψ0, Ts, ω_c = 60,
    ω_o = κ_o = 120, ρ = 7/10); ι = −2/(2N+5) is −2/15 at the paper's N = 5."""
    N = n + m
    return parse_spec(
        {
            "name": f"o{n}{m}",
            "plant": {"order": n, "input_gain": "1/4.15e-6"},
            "disturbance": {"order": m},
            "controller": {"rho": "7/10", "poles": {"bandwidth": 60, "damping": 1}},
            "observer": {"iota": f"-2/{2 * N + 5}", "poles": {"bandwidth": 120, "damping": 1, "kappa": 120}},
            "sampling": {"period": "1e-4"},
        }
    )


def _at(spec: Spec, scalar: str) -> Design:
    return derive(dataclasses.replace(spec, codegen=dataclasses.replace(spec.codegen, scalar=scalar)))


def _implicit(spec: Spec) -> Spec:
    return dataclasses.replace(spec, codegen=dataclasses.replace(spec.codegen, scheme="implicit"))


def cases(sizes: Sizes) -> list[Case]:
    """The paper's design and its baseline, then the other orders, each at both scalars;
    then the same with the implicit scheme."""
    paper = load_spec(EXAMPLE)
    specs = [("paper FT (2,3)", paper), ("paper GPI (2,3)", paper.linear_baseline())]
    specs += [(f"FT ({n},{m})", order_spec(n, m)) for n, m in sizes.orders]
    specs += [(label + IMPLICIT, _implicit(spec)) for label, spec in specs]
    return [Case(label, _at(spec, scalar)) for label, spec in specs for scalar in SCALARS]


@dataclass
class Result:
    """Per variant: instructions and libm calls (by name) per step, ns per step, checksum."""

    instructions: dict[str, float]
    calls: dict[str, dict[str, float]]
    timing: runner.Timing

    @property
    def pow_calls(self) -> dict[str, float]:
        return {v: c["pow"] for v, c in self.calls.items()}


def measure(all_cases: list[Case], sizes: Sizes, root: Path, jobs: int) -> list[Result]:
    """Write (serially: CasADi), compile and callgrind (in parallel), then time (serially)."""
    folders = [root / f"case{i}" for i in range(len(all_cases))]
    for case, folder in zip(all_cases, folders):
        runner.write_sources(case.design, folder)
    with ThreadPoolExecutor(jobs) as pool:
        exes = list(pool.map(lambda cf: runner.compile_driver(cf[0].design, cf[1]), zip(all_cases, folders)))
        # instruction counts do not depend on load, so callgrind runs in parallel
        jobs_cg = {
            (i, v, k): pool.submit(runner.callgrind, exe, runner.step_symbol(c.design, v), v, k)
            for i, (c, exe) in enumerate(zip(all_cases, exes))
            for v in runner.VARIANTS
            for k in (sizes.k_low, sizes.k_high)
        }
        counts = {key: job.result() for key, job in jobs_cg.items()}
    results = []
    for i, exe in enumerate(exes):  # timing: one driver at a time, nothing else of ours running
        per = {v: runner.per_step(counts[i, v, sizes.k_low], counts[i, v, sizes.k_high], sizes.k_low, sizes.k_high) for v in runner.VARIANTS}
        results.append(Result({v: per[v][0] for v in per}, {v: per[v][1] for v in per}, runner.timing(exe, sizes.time_steps, sizes.time_reps)))
    return results


def _agreement(t: runner.Timing) -> float:
    ref = t.checksum["rftc"]
    return max(abs(t.checksum[v] - ref) / max(abs(ref), 1e-300) for v in ("casadi", "naive"))


def print_step_tables(all_cases: list[Case], results: list[Result], sizes: Sizes) -> None:
    rows = []
    for case, res in zip(all_cases, results):
        ir, pw = res.instructions, res.pow_calls
        logexp = res.calls["rftc"]
        rows.append(
            [
                case.label,
                case.scalar,
                *(report.fmt(pw[v], 2) for v in runner.VARIANTS),
                f"{report.fmt(logexp['log'], 2)}/{report.fmt(logexp['exp'], 2)}",
                *(report.fmt(ir[v]) for v in runner.VARIANTS),
                report.fmt(ir["rftc"] / ir["casadi"], 3),
                report.fmt(ir["rftc"] / ir["naive"], 3),
            ]
        )
    report.table(
        f"1a. instructions per step (callgrind inclusive, (Ir(K2) - Ir(K1))/(K2 - K1), K1 = {sizes.k_low}, "
        f"K2 = {sizes.k_high}); a = rftc, b = CasADi, c = naive",
        ["design (n,m)", "scalar", "pow a", "pow b", "pow c", "log/exp a", "Ir a", "Ir b", "Ir c", "a/b", "a/c"],
        rows,
    )
    rows = []
    for case, res in zip(all_cases, results):
        ns = res.timing.ns
        rows.append(
            [
                case.label,
                case.scalar,
                *(report.fmt(ns[v]) for v in runner.VARIANTS),
                report.fmt(ns["rftc"] / ns["casadi"], 3),
                report.fmt(ns["rftc"] / ns["naive"], 3),
                f"{_agreement(res.timing):.1e}",
            ]
        )
    report.table(
        f"1b. ns per step (median of {sizes.time_reps} rounds of {sizes.time_steps} steps, interleaved); checksum = max relative difference of b, c from a",
        ["design (n,m)", "scalar", "ns a", "ns b", "ns c", "a/b", "a/c", "checksum"],
        rows,
    )


def simulation_throughput(sizes: Sizes) -> list[tuple[str, int, float, float]]:
    """Closed-loop samples/s of the CasADi reference and of C in the loop (bench/sim_throughput.py)."""
    print(f"\n## 3. simulation throughput, experiment 1's loop stretched to K samples (median of {sizes.sim_repeat})")
    return sim_throughput.print_table(str(EXAMPLE), sizes.sim_sizes, sizes.sim_repeat)


def print_goals(
    all_cases: list[Case], results: list[Result], times: list[design_time.DesignTime], sim_rows: list[tuple[str, int, float, float, float]]
) -> None:
    """The goals, judged on the paper's design; the other orders are listed beside it."""
    print("\n## goals")
    implicit = [(c, r) for c, r in zip(all_cases, results) if c.label.endswith(IMPLICIT)]
    explicit = {(c.label, c.scalar): r for c, r in zip(all_cases, results) if not c.label.endswith(IMPLICIT)}
    finite = [(c, r) for c, r in zip(all_cases, results) if not c.design.is_linear and not c.label.endswith(IMPLICIT)]
    for scalar in SCALARS:
        ratios = [(c.label, r.instructions["rftc"] / r.instructions["casadi"]) for c, r in finite if c.scalar == scalar]
        paper = ratios[0][1]  # cases() puts the paper's design first
        others = "".join(f", {label} {ratio:.3f}" for label, ratio in ratios[1:])
        print(
            report.goal(
                f"finite-time step <= {GOAL_RATIO}x CasADi's instructions, {scalar}",
                paper <= GOAL_RATIO,
                f"{ratios[0][0]} {paper:.3f}" + (f" (other orders{others[1:]})" if others else ""),
            )
        )
    pows: dict[str, list[float]] = {}  # label -> [double, float] pow calls per step
    limits = {c.label: 1 + c.design.n for c, _ in finite}
    for c, r in finite:
        pows.setdefault(c.label, []).append(r.pow_calls["rftc"])
    print(
        report.goal(
            "pow calls per finite-time step <= 1 + n (double/float)",
            all(p <= limits[label] + 1e-9 for label, ps in pows.items() for p in ps),
            ", ".join(f"{label} {'/'.join(f'{p:.2f}' for p in ps)} (limit {limits[label]})" for label, ps in pows.items()),
        )
    )
    ratios = [
        (c.label[: -len(IMPLICIT)], r.instructions["rftc"] / explicit[c.label[: -len(IMPLICIT)], "double"].instructions["rftc"], r)
        for c, r in implicit
        if c.scalar == "double"
    ]
    if ratios:
        label, paper_ratio, _ = ratios[0]
        others = ", ".join(f"{lb} {ratio:.3f}" for lb, ratio, _ in ratios[1:])
        print(
            report.goal(
                f"implicit step <= {GOAL_IMPLICIT}x the explicit step's instructions, double",
                paper_ratio <= GOAL_IMPLICIT,
                f"{label} {paper_ratio:.3f}" + (f" (other designs {others})" if others else ""),
            )
        )
        calls = ", ".join(f"{lb} {'/'.join(report.fmt(r.calls['rftc'][k], 2) for k in ('pow', 'log', 'exp'))}" for lb, _, r in ratios)
        casadi = ", ".join(f"{lb} {r.instructions['rftc'] / r.instructions['casadi']:.3f}" for lb, _, r in ratios)
        print(f"- implicit step, pow/log/exp calls per step (double): {calls}")
        print(f"- implicit step against CasADi's codegen of the same algorithm (Ir a/b, double): {casadi}")
    last = times[-1]
    print(report.goal(f"derive + render at N = {last.N} under {GOAL_DESIGN_S} s", last.total_s < GOAL_DESIGN_S, f"{last.total_s * 1e3:.1f} ms (median)"))
    longest = max(k for _, k, _, _, _ in sim_rows)
    at = [(name, ref, c) for name, k, _vm, ref, c in sim_rows if k == longest]
    print(
        report.goal(
            f"C-in-the-loop >= {GOAL_C_LOOP:.0e} samples/s (at {longest} samples)",
            all(c >= GOAL_C_LOOP for _, _, c in at),
            ", ".join(f"{name} {c:.3g}/s (compiled reference {ref:.3g}/s)" for name, ref, c in at),
        )
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="tiny sizes for CI: the paper's order, few steps")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="parallel compiles and callgrind runs")
    args = parser.parse_args()
    sizes = SMOKE if args.smoke else FULL
    report.ensure_valgrind()
    print("# rftc benchmarks" + (" (smoke sizes: numbers are not meaningful)" if args.smoke else ""))
    for line in report.machine_lines(runner.CC, runner.CFLAGS):
        print(line, flush=True)
    # design time first: it alone may see the templates compiled for the first time
    cold, times = design_time.collect(list(sizes.design_sizes), sizes.design_repeat)
    all_cases = cases(sizes)
    with tempfile.TemporaryDirectory(prefix="rftc-bench-") as tmp:
        results = measure(all_cases, sizes, Path(tmp), args.jobs)
    print_step_tables(all_cases, results, sizes)
    print("\n## 2. design time (n = 2, m = N - 2; bench/design_time.py)")
    design_time.print_table(cold, times, sizes.design_repeat)
    sim_rows = simulation_throughput(sizes)
    print_goals(all_cases, results, times, sim_rows)


if __name__ == "__main__":
    main()
