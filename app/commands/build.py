"""``rftc report`` and ``rftc build``: the design report, and design → C → verify → report.

Everything is computed and rendered in memory (the C is compiled from a temporary
folder), then written into DIR in one move: a failure leaves DIR as it was, and files in
DIR that rftc did not write are never replaced without --force.
"""

from __future__ import annotations

import argparse
import functools
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING

from rftc.commands.build_output import finish, precheck
from rftc.commands.verify import target_board
from rftc.designer.design import Design
from rftc.designer.errors import SpecError
from rftc.designer.joints import JointsDesign
from rftc.designer.spec.text import read_spec_text
from rftc.designer.targets import BANNER_MARK
from rftc.designer.targets.cortex_m4f.target import BOARDS, Board
from rftc.designer.templating import render
from rftc.pipeline import certified_any, generate, prepare_verify, verify_tasks
from rftc.reporting.defaults import REALISATIONS as SENSOR_REALISATIONS

if TYPE_CHECKING:  # CasADi and matplotlib load only when a report is built
    from rftc.reporting.document import Section
    from rftc.reporting.robustness import Robustness
    from rftc.verification.checks.verify import VerificationReport
    from rftc.verification.studies.finite_time import FiniteTimeStudy
    from rftc.verification.studies.suite import Suite

#: the most --sensor-realisations: 125 times the default, minutes of runs (docs/limits.md)
MAX_SENSOR_REALISATIONS = 1000


class Progress:
    """Numbered progress lines on stderr with the time each step took."""

    def __init__(self, command: str, steps: int) -> None:
        from rftc.output.bars import bar

        self.command, self.steps, self.done = command, steps, 0
        self.start = self.last = time.perf_counter()
        self.timings: dict[str, float] = {}
        self.bar = bar(steps, f"rftc {command}", unit="step")  # on a terminal: one bar, the stage its name

    def step(self, label: str) -> None:
        self.done += 1
        if self.bar is not None:
            self.bar.set_description_str(f"rftc {self.command} [{self.done}/{self.steps}] {label}")
        else:
            print(f"rftc {self.command}: [{self.done}/{self.steps}] {label} ...", file=sys.stderr, flush=True)
        self.current = label
        self.last = time.perf_counter()

    def finish_step(self) -> None:
        self.timings[self.current] = time.perf_counter() - self.last
        if self.bar is not None:
            self.bar.update(1)
            if self.done >= self.steps:
                self.bar.close()

    def __call__(self, message: str) -> None:  # sub-steps of a long step
        if self.bar is not None:
            self.bar.write(f"rftc {self.command}:       {message}", file=sys.stderr)
        else:
            print(f"rftc {self.command}:       {message}", file=sys.stderr, flush=True)


def comparison_intro(design: Design, name: str) -> str:
    """The report's words for what every comparison in it is against."""
    if design.compared_with_tuned_peer:
        peer = designs_words(design.baseline())
        return f"against {name}, the linear GPIO/GPI design (eq. 21) tuned by rftc tune for the same sensor ([comparison]: {peer})."
    return (
        f"against its linear GPIO/GPI baseline {name} (eq. 21) with the same poles: the paper's untuned gains, not a linear design "
        "tuned for the sensor (rftc tune writes one into [comparison])."
    )


def designs_words(d: Design) -> str:
    obs, ctrl = d.spec.observer.poles, d.spec.controller.poles
    return f"m = {d.m}, observer bandwidth {_num(obs.bandwidth)}, controller bandwidth {_num(ctrl.bandwidth)}"


def _num(x: object) -> str:
    return "as stated" if x is None else f"{float(x):.4g}"  # type: ignore[arg-type]


def _certified(spec_path: str) -> Design | JointsDesign:
    """The spec's design of either form, loaded and certified once; a linear one is exit 2."""
    design = certified_any(spec_path)
    if design.is_linear:
        raise SpecError(
            "controller.rho",
            "the report compares a finite-time design with its linear baseline; this spec is already linear (rftc generate and verify take it)",
        )
    return design


def produce(
    design: Design,
    spec_text: str,
    progress: Progress,
    sensor_realisations: int = SENSOR_REALISATIONS,
    period_study: bool = False,
    c_files: dict[str, dict[str, str]] | None = None,
    board: Board | None = None,
) -> tuple[dict[str, str | bytes], bool, dict[str, dict[str, str]]]:
    """The report's files, whether every verification check passed, and the C per design.

    ``c_files``: the C of both designs when already generated (``generate_both``).
    ``sensor_realisations`` encoder offsets per row of the sensor-robustness section (0: no
    section); ``period_study``: add the sample-period study (``rftc.reporting.period``);
    ``board``: add the sign-off table on that Cortex-M board (``rftc.reporting.signoff``).
    Everything independent shares one pool and is queued before anything is awaited, so
    that no worker idles at a step's end while there is work: the bisections and the linear
    prediction first (the longest tasks), the finite-time study (its figure drawn in the same
    task), the robustness compiles, the verifications, the experiments, then the robustness
    runs, the experiments' figures and the robustness figure as soon as what they need is
    there; the main process writes the report's text while the workers draw. A step's timing
    is when its results were in. The compiles the runs need are best started before
    (``start_compiles``, as ``rftc build`` does); what is not, the workers compile.
    """
    from rftc.reporting.finite_time import study_with_figure
    from rftc.reporting.results import _clean, dumps, results_document
    from rftc.verification.pool import Pool, call
    from rftc.verification.studies.suite import assemble_suite, suite_tasks

    designs = [design, design.baseline()]
    progress.step("generate C for the design and its baseline")
    c_files = c_files if c_files is not None else {d.name: generate(d) for d in designs}  # type: ignore[misc]
    progress.finish_step()
    robustness = plan = None
    if sensor_realisations:
        from rftc.reporting.robustness import plan as robustness_plan
        from rftc.sweeps.engine import PoolWork, with_point

        plan = robustness_plan(design, spec_text, sensor_realisations)
        sweep = PoolWork(plan.work, plan.batch)
    if plan is not None:
        sweep.start_plant_objects()  # the robustness compiles link it in the workers
    tasks = suite_tasks(design)
    order = tasks.longest_first()
    with tempfile.TemporaryDirectory(prefix="rftc-verify-") as tmp, Pool() as pool:
        checks = verify_tasks(design, Path(tmp), c_files)
        suite_futures = [pool.submit(call, t) for t in order[:3]]
        studying = pool.submit(study_with_figure, design)
        compiles = [pool.submit(call, t) for t in sweep.compile_tasks()] if plan is not None else []
        verify_futures = [pool.submit(call, t) for t in checks]
        suite_futures += [pool.submit(call, t) for t in order[3:]]
        progress.step("verify the C against the CasADi reference (experiment 1)")
        progress(f"{len(order) + len(checks) + len(compiles) + 1} tasks queued on {pool.workers} worker(s)")
        runs = [(i, pool.submit(call, t)) for i, t in sweep.batch_tasks([f.result() for f in compiles])] if plan is not None else []
        reports = [f.result() for f in verify_futures]
        progress.finish_step()
        progress.step("run the paper's experiments on the simulated rig")
        suite = assemble_suite(design, tasks, [f.result() for f in suite_futures], time.perf_counter() - progress.start)
        progress.finish_step()
        from rftc.reporting.sections import experiment_sections

        exp_sections, figure_jobs = experiment_sections(suite)
        drawn = {path: pool.submit(call, job) for path, job in figure_jobs.items()}
        progress.step("the finite-time claim: FTSO and GPIO on the exact chain at Ts and Ts/2")
        study, claim_figures = studying.result()
        progress.finish_step()
        if plan is not None:
            from rftc.reporting.robustness import BITS, robustness_figures
            from rftc.reporting.robustness import table as robustness_table

            progress.step(f"sensor robustness: experiment 1 with encoders of 2^{BITS[0]}…2^{BITS[-1]} counts, C in the loop")
            rows = [row for i, f in runs for row in with_point(i, f.result())]
            robustness = robustness_table(design, plan, rows, time.perf_counter() - progress.last)
            drawn.update({path: pool.submit(call, job) for path, job in robustness_figures(robustness, (design.name, designs[1].name)).items()})
            progress(f"{len(rows)} runs")
            progress.finish_step()
        periods = None
        if period_study:
            from rftc.reporting.period import period_section

            progress.step("sample-period study: every scheme at Ts = 0.1 ... 5 ms, C in the loop")
            periods = period_section(design)
            progress.finish_step()
        signoff = None
        if board is not None:
            from rftc.reporting.signoff import signoff_section
            from rftc.verification.pil.signoff import signoff as signoff_rows

            progress.step(f"sign-off on {board.target}: flash, RAM, stack, instructions per step on QEMU {board.machine}")
            with tempfile.TemporaryDirectory(prefix="rftc-signoff-") as where:
                signoff = signoff_rows(design, board, Path(where))
            progress.finish_step()
        progress.step("figures, report.html, report.md, results.json")
        extra = [signoff_section(design, board, signoff)] if board is not None and signoff is not None else []
        files, passed, facts = report_texts(design, spec_text, c_files, reports, suite, study, robustness, periods, exp_sections, extra)
        files.update(claim_figures)
        files.update({path: f.result() for path, f in drawn.items()})
    progress.finish_step()
    document = results_document(suite, reports, facts, dict(progress.timings), study)
    from rftc.reporting.headline import headline_rows, warnings_of

    rows = headline_rows(suite)
    document["headline"] = _clean([row.as_dict() for row in rows])
    for warning in warnings_of(suite, rows):  # chatter, saturation, loss: findings, said where the user looks
        print(f"rftc {progress.command}: warning: {warning}", file=sys.stderr, flush=True)
    if robustness is not None:
        from rftc.reporting.robustness import robustness_results

        document["sensor_robustness"] = robustness_results(robustness)
    if board is not None and signoff is not None:
        from rftc.reporting.signoff import signoff_results

        document["signoff"] = signoff_results(board, signoff)
    files["results.json"] = dumps(document)
    from rftc.reporting.traces import FILE as TRACES
    from rftc.reporting.traces import suite_parquet

    files[TRACES] = suite_parquet(suite)
    return files, passed, c_files


def documents(
    design: Design,
    spec_text: str,
    c_files: dict[str, dict[str, str]],
    reports: list[VerificationReport],
    suite: Suite,
    study: FiniteTimeStudy,
    robustness: Robustness | None,
    periods: Section | None,
    exp_sections: list[Section],
    figures: dict[str, bytes],
) -> tuple[dict[str, str | bytes], bool, dict[str, dict]]:
    """report.html and report.md around ``exp_sections``, and every figure they show:
    ``figures`` (the experiments' at least), and those of the finite-time claim and the
    sensor robustness drawn here unless ``figures`` has them; whether every check passed;
    the facts of the C for results.json."""
    from rftc.reporting.finite_time import claim_figures
    from rftc.reporting.robustness import robustness_figures

    files, passed, facts = report_texts(design, spec_text, c_files, reports, suite, study, robustness, periods, exp_sections)
    jobs = {**claim_figures(study), **(robustness_figures(robustness, (design.name, design.baseline().name)) if robustness is not None else {})}
    files.update({path: job() for path, job in jobs.items() if path not in figures})
    files.update(figures)
    return files, passed, facts


def report_texts(
    design: Design,
    spec_text: str,
    c_files: dict[str, dict[str, str]],
    reports: list[VerificationReport],
    suite: Suite,
    study: FiniteTimeStudy,
    robustness: Robustness | None,
    periods: Section | None,
    exp_sections: list[Section],
    extra: list[Section] | None = None,
) -> tuple[dict[str, str | bytes], bool, dict[str, dict]]:
    """report.html and report.md around ``exp_sections`` (without the figures they show),
    with the ``extra`` sections before the discussion; whether every check passed; the
    facts of the C for results.json."""
    from rftc.reporting.finite_time import finite_time_section
    from rftc.reporting.sections import c_facts, c_section, design_section, discussion_section, verify_section
    from rftc.reporting.symbolic import symbolic_section

    designs = [design, design.baseline()]
    claim = finite_time_section(study, suite.kind.key)
    facts = c_facts(designs, c_files)
    spec_section, *derived = design_section(design, spec_text)
    sections = [*exp_sections, claim]  # the result first; how it was made after it
    if robustness is not None:
        from rftc.reporting.robustness import robustness_section

        sections.append(robustness_section(robustness, design, (design.name, designs[1].name)))
    if periods is not None:
        sections.append(periods)
    sections += extra or []
    sections.append(discussion_section(suite))
    sections += [*derived, symbolic_section(design), c_section(designs, facts), verify_section(reports), spec_section]
    passed = all(c.passed for r in reports for c in r.checks)
    from rftc.designer.sensor_check import sensor_warning
    from rftc.reporting.headline import headline_rows, headline_section

    warning = sensor_warning(design)
    intro = [
        f"Design {design.name}: n = {design.n}, m = {design.m}, finite-time FTSO (eq. 11) + FTOF law (eq. 12), " + comparison_intro(design, designs[1].name),
        "Verification: " + ("every check passed." if passed else "SOME CHECKS FAILED (see Verification)."),
        *([f"Warning: {warning}."] if warning else []),
    ]
    lead = headline_section(suite, headline_rows(suite), _sensor_line(robustness))
    return render_report(design, intro, lead, sections), passed, facts


def render_report(design: Design | JointsDesign, intro: list[str], lead: Section, sections: list[Section]) -> dict[str, str | bytes]:
    """report.html and report.md of a design of J >= 1 joints: the one pair of templates."""
    from rftc.reporting.document import as_context

    context = {
        "title": f"rftc design report: {design.name}",
        "intro": intro,
        "lead": as_context([lead]),
        "sections": as_context(sections),
        "banner_mark": BANNER_MARK,
        "spec_sha256": design.spec.source_sha256,
    }
    files: dict[str, str | bytes] = {}
    files["report.html"] = render("report/report.html.jinja", template="report.html.jinja", **context)
    files["report.md"] = render("report/report.md.jinja", template="report.md.jinja", **context)
    return files


def _sensor_line(robustness: Robustness | None) -> str | None:
    """The sensor-robustness section's finding in one sentence, for the headline."""
    if robustness is None:
        return None
    from rftc.reporting.robustness import worse_bits, worse_words

    return worse_words(robustness, ("LOSS: " if worse_bits(robustness) else "") + "sensor robustness (section below): ")


def start_compiles(design: Design) -> None:
    """Start, in the background, the compiles the build's runs need: the plant's C that
    ``verify`` links and the compiled reference loops (``verification/reference/compiled.py``) of
    the suite and the finite-time study (starting twice is free). The workers forked
    meanwhile wait for what they need (``verification/background_cc.py``)."""
    from rftc.verification.reference.compiled import start_compiles as start_loops
    from rftc.verification.studies import finite_time
    from rftc.verification.studies import suite as suite_runs

    prepare_verify(design)
    start_loops(suite_runs.reference_keys(design) | finite_time.reference_keys(design))


def generate_both(design: Design | JointsDesign) -> dict[str, dict[str, str]]:
    """The C of the design and of its linear baseline, by design name: generated once per
    build, for the folder's check and for what the build verifies and writes."""
    return {d.name: dict(generate(d)) for d in (design, design.baseline())}  # type: ignore[misc]


def claim_figures_of(groups: list[tuple[list[int], Design]]) -> dict[tuple[int, ...], str]:
    """The finite-time figure of each group of joints (one group: the single joint's path)."""
    from rftc.reporting.finite_time import FIGURE

    return {tuple(joints): FIGURE if len(groups) == 1 else f"figures/finite_time_joint{joints[0]}.png" for joints, _ in groups}


def joint_groups(design: JointsDesign) -> list[tuple[list[int], Design]]:
    """The joints that share an observer and a law (equal specs), each group with one of its
    joints' designs: what the per-joint sections that depend on the law alone are made of."""
    groups: list[tuple[list[int], Design]] = []
    for j, d in enumerate(design.joints):
        same = next((g for g in groups if g[1].spec == d.spec), None)
        if same is None:
            groups.append(([j], d))
        else:
            same[0].append(j)
    return groups


def _joints_words(joints: list[int], total: int) -> str:
    if len(joints) == total:
        return "every joint" if total > 1 else ""
    return ("joint " if len(joints) == 1 else "joints ") + ", ".join(map(str, joints))


def produce_joints(
    design: JointsDesign, spec_text: str, progress: Progress, sensor_realisations: int, c_files: dict[str, dict[str, str]]
) -> tuple[dict[str, str | bytes], bool]:
    """:func:`produce` of a multi-joint design (J > 1): the C's verification (every check of
    ``checks.verify_joints_design``), the finite-time claim per group of joints sharing a law,
    the sensor robustness on the workers while this process runs the arm's experiments (C in
    the loop); then the report from the same sections and templates as one joint's."""
    from rftc.commands.joints_design import inertia_words
    from rftc.output.bars import bar
    from rftc.pipeline import prepare_verify_joints, verify_joints
    from rftc.reporting.finite_time import finite_time_section, study_with_figure
    from rftc.reporting.headline import arm_headline_rows, arm_sweep_line, result_section
    from rftc.reporting.results import _clean, dumps, joints_results_document
    from rftc.reporting.robustness import Pending, joints_robustness_results
    from rftc.reporting.sections import (
        arm_discussion_section,
        arm_experiment_sections,
        arm_tables,
        c_facts,
        c_section,
        joints_design_sections,
        verify_section,
    )
    from rftc.reporting.symbolic import symbolic_section
    from rftc.verification.experiments import arm_kind
    from rftc.verification.pool import Pool, call
    from rftc.verification.studies.suite import run_study, study_runs

    designs = [design, design.baseline()]
    names = (design.name, designs[1].name)
    groups = joint_groups(design)
    claim_figure = claim_figures_of(groups)
    progress.step("generate C for the design and its baseline")
    progress.finish_step()
    from rftc.verification.reference.compiled import start_compiles as start_loops
    from rftc.verification.studies import finite_time

    prepare_verify_joints(design)  # in this process, before the workers fork (they wait for these compiles)
    start_loops(set().union(*(finite_time.reference_keys(d) for _, d in groups)))
    with Pool() as pool:
        verifying = pool.submit(call, functools.partial(verify_joints, design, c_files))
        studying = [pool.submit(study_with_figure, d, claim_figure[tuple(joints)]) for joints, d in groups]
        pending = Pending(pool, design, sensor_realisations, names) if sensor_realisations else None
        progress.step("run the experiments on the simulated arm (C in the loop)")
        runs_bar = bar(study_runs(design), f"rftc {progress.command}: arm experiments", unit="run")
        study = run_study(design, c_files, (lambda: runs_bar.update(1)) if runs_bar is not None else (lambda: None))
        if runs_bar is not None:
            runs_bar.close()
        progress.finish_step()
        tables = arm_tables(study, design)
        exp_sections, figure_jobs = arm_experiment_sections(study, design, *tables)
        drawn = {path: pool.submit(call, job) for path, job in figure_jobs.items()}
        progress.step("verify the C against the CasADi reference (experiment 1)")
        reports = verifying.result()
        progress.finish_step()
        progress.step("the finite-time claim: FTSO and GPIO on the exact chain at Ts and Ts/2, per law")
        claims = [f.result() for f in studying]
        progress.finish_step()
        robustness_section, files = None, {}
        if pending is not None:
            progress.step("sensor robustness: experiment 1 with encoders, C in the loop, per joint")
            robustness, robustness_section, figures = pending.result()
            files.update(figures)
            progress.finish_step()
        progress.step("figures, report.html, report.md, results.json")
        spec_section, *derived = joints_design_sections(design, spec_text)
        facts = c_facts(designs, c_files)
        kind = arm_kind(design)
        sections = list(exp_sections)
        for (joints, _), (claim, figure) in zip(groups, claims):
            sec = finite_time_section(claim, kind.key, claim_figure[tuple(joints)], _joints_words(joints, design.J))
            sec.anchor += "" if len(groups) == 1 else f"-joint{joints[0]}"
            sections.append(sec)
            files.update(figure)
        if robustness_section is not None:
            sections.append(robustness_section)
        sections.append(arm_discussion_section(study, design, *tables))
        sections += derived
        for joints, d in groups:
            sym = symbolic_section(d)
            words = _joints_words(joints, design.J)
            sym.title, sym.anchor = f"{sym.title}, {words}", f"{sym.anchor}-joint{joints[0]}"
            sections.append(sym)
        sections += [c_section(designs, facts), verify_section(reports), spec_section]
        passed = all(c.passed for r in reports for c in r.checks)
        rows = arm_headline_rows(study, design)
        for row in rows:
            for warning in row.warnings:
                print(f"rftc {progress.command}: warning: {row.experiment}, {warning}", file=sys.stderr, flush=True)
        lead = result_section(names, kind.output, kind.input, rows, study.window, True, arm_sweep_line(study, design))
        intro = [
            f"Design {design.name}: {design.J} joints coupled through M0 (eq. 20), {inertia_words(design)}; each joint (n = {design.n}) has its own "
            "finite-time FTSO (eq. 11) and FTOF law (eq. 12) with unit input gain, the torque τ = M0(q)·v saturated per joint, the observers fed "
            f"a = M0(q)⁻¹·τ_sat; against its linear GPIO/GPI baseline {names[1]} (eq. 21) with the same poles and M0. The rig is the simulated arm of "
            f"this spec's [rig] (C in the loop, from rest at q = 0); every joint reads through the {design.spec.rig.sensor.describe()}.",
            "Verification: " + ("every check passed." if passed else "SOME CHECKS FAILED (see Verification)."),
        ]
        files.update(render_report(design, intro, lead, sections))
        files.update({path: f.result() for path, f in drawn.items()})
    progress.finish_step()
    document = joints_results_document(
        design,
        study.window,
        tables,
        study.gain_errors,
        reports,
        facts,
        dict(progress.timings),
        [(joints, claim) for (joints, _), (claim, _) in zip(groups, claims)],
    )
    document["headline"] = _clean([row.as_dict() for row in rows])
    if pending is not None:
        document["sensor_robustness"] = joints_robustness_results(robustness)
    files["results.json"] = dumps(document)
    from rftc.reporting.traces import FILE as TRACES
    from rftc.reporting.traces import study_parquet

    files[TRACES] = study_parquet(study, design)
    return files, passed


def _run(args: argparse.Namespace, command: str, with_c: bool) -> int:
    design = _certified(args.spec)
    if isinstance(design, Design):
        start_compiles(design)  # on the other core, while this process generates the C and loads the report's modules
    c_files = generate_both(design)
    spec_text = read_spec_text(args.spec)
    realisations = SENSOR_REALISATIONS if args.sensor_realisations is None else args.sensor_realisations
    if realisations < 0 or realisations > MAX_SENSOR_REALISATIONS:
        # unbounded, 10,000,000 planned for minutes before anything ran (attack round 2)
        raise SpecError("--sensor-realisations", f"must be an integer in 0..{MAX_SENSOR_REALISATIONS} (e.g. {SENSOR_REALISATIONS})", realisations)
    from rftc.reporting.robustness import FIGURE as ROBUSTNESS_FIGURE
    from rftc.reporting.sections import figure_paths
    from rftc.reporting.traces import FILE as TRACES

    if isinstance(design, JointsDesign):
        from rftc.reporting.sections import joint_figure_path
        from rftc.verification.experiments import check_run

        if getattr(args, "target", None) is not None:
            raise SpecError("--target", "the sign-off runs a single-joint design on the board (J = 1); a multi-joint design is not supported yet", args.target)
        if args.period_study:
            raise SpecError(
                "--period-study",
                "is single-joint for now: it runs every scheme (the implicit one too) C in the loop on one joint's rig, and an arm's joints have no rig of their own",
            )
        check_run(design)  # a bad duration or period is exit 2 before the first step
        claims = claim_figures_of(joint_groups(design)).values()
        precheck(args.output, [*(joint_figure_path(j) for j in range(design.J)), *claims, ROBUSTNESS_FIGURE, TRACES], c_files if with_c else None, args.force)
        progress = Progress(command, 5 + bool(realisations))
        files, passed = produce_joints(design, spec_text, progress, realisations, c_files)
        if getattr(args, "no_traces", False):
            files.pop(TRACES, None)
        return finish(command, args, files, c_files if with_c else None, passed, progress.start)
    from rftc.designer.sensor_check import sensor_warning

    warning = sensor_warning(design)
    if warning:
        print(f"rftc {command}: warning: {warning}", file=sys.stderr)

    precheck(args.output, [*figure_paths(design.spec), ROBUSTNESS_FIGURE, TRACES], c_files if with_c else None, args.force)
    board = target_board(getattr(args, "target", None), {})
    progress = Progress(command, 5 + bool(realisations) + bool(args.period_study) + bool(board))
    files, passed, _ = produce(design, spec_text, progress, realisations, args.period_study, c_files, board)
    if getattr(args, "no_traces", False):
        files.pop(TRACES, None)
    return finish(command, args, files, c_files if with_c else None, passed, progress.start)


def cmd_report(args: argparse.Namespace) -> int:
    return _run(args, "report", with_c=False)


def cmd_build(args: argparse.Namespace) -> int:
    return _run(args, "build", with_c=True)


def add_parsers(subparsers: argparse._SubParsersAction) -> None:
    for name, func, help_text in (
        ("report", cmd_report, "run the verification and the paper's experiments and write the design report"),
        ("build", cmd_build, "the main job: design, generate the C, verify it, run the experiments, write the report"),
    ):
        p = subparsers.add_parser(
            name,
            help=help_text,
            description=help_text[0].upper() + help_text[1:] + ". Writes report.html (readable offline in a browser, "
            "images linked relatively from figures/), report.md, results.json and figures/ into DIR"
            + (", and the generated C under DIR/c/" if name == "build" else "")
            + ". Exit 1 when a verification check fails (the report is still written).",
        )
        p.add_argument("spec", metavar="SPEC", help="path of the TOML design spec (its [rig], or the chain with its defaults)")
        p.add_argument("-o", "--output", metavar="DIR", required=True, help="folder to write (created if missing)")
        p.add_argument("--force", action="store_true", help="overwrite files in DIR that rftc did not write")
        p.add_argument(
            "--sensor-realisations",
            type=int,
            default=None,  # None: the section's default (SENSOR_REALISATIONS; the same REALISATIONS per joint for a multi-joint spec)
            metavar="K",
            help=f"encoder zero offsets per row of the sensor-robustness section (default {SENSOR_REALISATIONS}; 0 leaves the section out; a multi-joint spec: per joint, its own draws)",
        )
        p.add_argument(
            "--target",
            choices=tuple(BOARDS),
            help="add the sign-off table of this Cortex-M target (flash, RAM, stack, instructions per step on the "
            "emulated board, rftc's C and CasADi's, float and double) to the report and results.json; "
            "needs the ARM toolchain and QEMU (docs/targets-cortex-m.md)",
        )
        p.add_argument(
            "--no-traces",
            action="store_true",
            help="leave out traces.parquet, the time series of every run the report shows (29 MB for the paper's example at Ts = 0.1 ms)",
        )
        p.add_argument(
            "--period-study",
            action="store_true",
            help="add the sample-period study (every scheme at Ts = 0.1 ... 5 ms, 35 controllers compiled: 13-20 s measured on 2 shared cores)",
        )
        p.set_defaults(func=func)
