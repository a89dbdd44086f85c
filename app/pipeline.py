"""The steps every command shares: load -> derive -> certify, generate, verify.

The CLI, ``rftc build`` and the public API (``rftc.certified_design``, ``rftc.generate``,
``rftc.verify``) all go through these functions, so a rule such as "only certified
designs get code" lives here once.
"""

from __future__ import annotations

import dataclasses
import functools
import tempfile
from collections.abc import Callable, Mapping
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING

from rftc.designer.codegen import generate_files
from rftc.designer.design import Design, derive
from rftc.designer.errors import SpecError
from rftc.designer.joints import JointsDesign, derive_joints, load_any_spec, validate_joints
from rftc.designer.joints_at import joints_at_values
from rftc.designer.spec.at import at_values
from rftc.designer.spec.model import Spec, load_spec
from rftc.designer.targets.cortex_m4f.target import Board
from rftc.designer.tunable import value_in_c

if TYPE_CHECKING:  # CasADi loads only when a verification runs
    from rftc.verification.checks.verify import VerificationReport
    from rftc.verification.plants.model import PlantModel
    from rftc.verification.pool import Pool

#: C sources per design name: {design name: {file name: text}}
CFiles = Mapping[str, Mapping[str, str]]


def certified_design(
    spec: Spec | str | Path,
    *,
    linear: bool = False,
    scalar: str | None = None,
    scheme: str | None = None,
) -> Design:
    """Load (when given a path), derive and certify a design.

    Parameters
    ----------
    spec : Spec or str or Path
        A parsed spec, or the path of a TOML spec.
    linear : bool
        Return the linear GPIO/GPI baseline (ι = 0, ρ = 1) with the same poles.
    scalar, scheme : str, optional
        Override ``codegen.scalar`` / ``codegen.scheme`` of the spec.

    Returns
    -------
    Design
        The exact design; raises ``CheckFailed`` (exit 1) when it is not certified
        Hurwitz and ``SpecError`` (exit 2) on bad input.

    Examples
    --------
    >>> import rftc
    >>> d = rftc.certified_design("examples/paper-manipulator.toml")
    >>> [str(c) for c in d.c], str(d.rho[0])
    (['3600', '120'], '7/13')
    """
    where = spec.name if isinstance(spec, Spec) else str(spec)
    parsed = spec if isinstance(spec, Spec) else load_spec(spec)
    overrides = {k: v for k, v in (("scalar", scalar), ("scheme", scheme)) if v}
    if overrides:
        parsed = dataclasses.replace(parsed, codegen=dataclasses.replace(parsed.codegen, **overrides))
    if linear:
        parsed = parsed.linear_baseline()
    return derive(parsed).require_certified(where)


def certified_any(
    spec: str | Path,
    *,
    linear: bool = False,
    scalar: str | None = None,
    scheme: str | None = None,
) -> Design | JointsDesign:
    """:func:`certified_design` for a spec of either form: a multi-joint spec
    (``plant.joints``) gives a :class:`~rftc.designer.joints.JointsDesign`, every joint
    certified, with the overrides applied to every joint."""
    parsed = load_any_spec(spec)
    if isinstance(parsed, Spec):
        return certified_design(parsed, linear=linear, scalar=scalar, scheme=scheme)
    overrides = {k: v for k, v in (("scalar", scalar), ("scheme", scheme)) if v}
    if overrides:
        joints = tuple(dataclasses.replace(j, codegen=dataclasses.replace(j.codegen, **overrides)) for j in parsed.joints)
        parsed = validate_joints(dataclasses.replace(parsed, joints=joints))
    if linear:
        parsed = parsed.linear_baseline()
    return derive_joints(parsed).require_certified(str(spec))


def generate(design: Design | JointsDesign, target: str = "c99") -> dict[str, str | bytes]:
    """The generated code of ``design`` for ``target``: {file name: text or bytes}.

    Parameters
    ----------
    design : Design
        A certified design.
    target : str
        ``c99`` (the standalone C, default), ``python``, ``fmu`` or ``cortex-m4f``
        (``rftc.designer.targets.target_names()``); another name is a SpecError (exit 2).
        Every target but ``fmu`` is text and deterministic; ``fmu`` compiles the binary
        for this platform and returns the packed ``NAME.fmu`` (needs a C compiler).

    Examples
    --------
    >>> import rftc
    >>> design = rftc.certified_design("examples/paper-manipulator.toml")
    >>> sorted(rftc.generate(design))
    ['CMakeLists.txt', 'Makefile', 'example_main.c', 'paper.c', 'paper.h']
    >>> sorted(rftc.generate(design, "python"))
    ['paper.c', 'paper.h', 'paper.py']
    """
    files: dict[str, str | bytes] = dict(generate_files(design, target))
    if target == "fmu":
        from rftc.output.fmu_package import package_fmu

        return package_fmu(design, files)
    return files


def verified_plant(design: Design) -> PlantModel:
    """The plant model ``verify`` runs the C of ``design`` with (the rig, ideal sensor)."""
    from rftc.verification.experiments import ideal_sensor, rig_plant

    return rig_plant(ideal_sensor(design.spec)).model


def prepare_verify(design: Design) -> None:
    """Start compiling the plant's C that ``verify`` will link, in the background."""
    from rftc.verification.harness.build import start_plant_object

    for d in designs_to_verify(design):
        start_plant_object(verified_plant(d))


def designs_to_verify(design: Design) -> list[Design]:
    """The design and, unless it is linear itself, its linear baseline."""
    return [design] if design.is_linear else [design, design.baseline()]


def verify(
    design: Design | JointsDesign,
    c_files: CFiles | None = None,
    c_dir: Path | None = None,
    experiment: int = 1,
    pool: Pool | None = None,
    settings: dict[str, Fraction] | None = None,
    time_limit: float | None = None,
    board: Board | None = None,
) -> list[VerificationReport]:
    """Check the C of ``design`` and of its baseline against the independent reference.

    ``settings`` ({"observer.bandwidth": ω, …}, names from ``codegen.tunable``): the C is
    set to these values after every init (``NAME_set_…``) and checked against the
    reference of the design regenerated at them (``rftc verify --set``).

    The C of each design is taken from ``c_dir`` (``NAME.h``/``NAME.c`` there), else from
    ``c_files``, else generated. Returns one ``VerificationReport`` per design; each has
    ``checks`` (``passed``, ``value``, ``tolerance``), ``bands`` and ``timings``. The
    designs are verified side by side on ``pool`` (a fresh default one when None).
    The C runs in child processes, each check's run at most ``time_limit`` seconds of CPU
    time (default: scaled to the experiment's samples, ``rftc.verification.harness.child``; a run
    that uses no CPU is stopped at ``c_child.wall_backstop`` of it in wall-clock time).
    ``board``: run the C on this Cortex-M board too (processor-in-the-loop, ``pil_checks``).
    A multi-joint design (J > 1) gets the same checks that have a meaning for J joints
    (``checks.verify_joints_design``) on the rig's arm; ``pool`` does not apply to it, and
    its ``settings`` keys name the joint (``joint.1.observer.bandwidth``; without
    ``joint.<j>.``, every joint's: ``rftc.designer.joints_at``).
    """
    from rftc.verification.pool import call, shared

    if isinstance(design, JointsDesign):
        return verify_joints(design, c_files, c_dir, experiment, time_limit, settings, board)

    with tempfile.TemporaryDirectory(prefix="rftc-verify-") as tmp:
        tasks = verify_tasks(design, Path(tmp), c_files, c_dir, experiment, settings, time_limit, board)
        with shared(pool) as p:
            return p.map(call, tasks)


def prepare_verify_joints(design: JointsDesign) -> None:
    """Start compiling the arm's plant C that :func:`verify_joints` links, in this process:
    a pool's workers forked after it wait for it instead of compiling their own (and leaving
    their folder behind: a forked worker leaves by os._exit)."""
    from rftc.verification.experiments import ideal_plant
    from rftc.verification.harness.build import start_plant_object

    start_plant_object(ideal_plant(design).model)


def verify_joints(
    design: JointsDesign,
    c_files: CFiles | None = None,
    c_dir: Path | None = None,
    experiment: int = 1,
    time_limit: float | None = None,
    settings: dict[str, Fraction] | None = None,
    board: Board | None = None,
) -> list[VerificationReport]:
    """:func:`verify` of a multi-joint design: the design's and the baseline's C (from
    ``c_dir`` where ``NAME.h``/``NAME.c`` are there, else ``c_files``, else generated) against
    the reference of eq. 20 on the rig's arm, experiment 1 (2: with the loads), over twice
    the verification horizon (DESIGN.md §9). SpecError for a rig but the arm or a run of
    too few or too many samples, before anything is compiled."""
    from rftc.verification.checks.verify import verify_joints_design
    from rftc.verification.experiments import CLOSED_LOOP_S, check_run, ideal_plant, rig_loads, rig_references

    if getattr(design.spec.rig, "kind", None) != "arm":
        raise SpecError("rig.kind", 'a multi-joint verify runs on [rig] kind = "arm"', getattr(design.spec.rig, "kind", None))
    check_run(design)
    # the design and its baseline at the settings (before anything is compiled: a bad key is exit 2)
    chosen = [(d, *joints_at_values(d.spec, settings or {})) for d in (design, design.baseline())]
    ts = float(design.spec.ts)
    samples = 2 * int(round(CLOSED_LOOP_S / ts))
    r = rig_references(design, samples)
    loads = rig_loads(design, samples) if experiment == 2 else None
    plant = ideal_plant(design)
    reports = []
    for d, at, setup in chosen:
        source = "generated"
        if c_dir is not None and (Path(c_dir) / f"{d.name}.h").is_file() and (Path(c_dir) / f"{d.name}.c").is_file():
            files = {f"{d.name}.{ext}": (Path(c_dir) / f"{d.name}.{ext}").read_text() for ext in ("h", "c")}
            source = f"from {c_dir}"
        elif c_files is not None and d.name in c_files:
            files = dict(c_files[d.name])
        else:
            files = {k: v for k, v in generate_files(d).items() if isinstance(v, str)}
        reference = derive_joints(at).require_certified("--set") if setup else d
        report = verify_joints_design(reference, files, r, loads, plant, time_limit, setup, board)
        report.source = source
        reports.append(report)
    return reports


def at_settings(design: Design, settings: dict[str, Fraction]) -> tuple[Design, tuple[tuple[str, float], ...]]:
    """(the design regenerated at ``settings``, the calls that set a tunable C to them):
    each value as the C receives it, the nearest double (float), on both sides."""
    if not settings:
        return design, ()
    exact = {p: value_in_c(v, design.spec.codegen.scalar) for p, v in settings.items()}
    return derive(at_values(design.spec, exact)), tuple((p, float(v)) for p, v in exact.items())


def verify_tasks(
    design: Design,
    folder: Path,
    c_files: CFiles | None = None,
    c_dir: Path | None = None,
    experiment: int = 1,
    settings: dict[str, Fraction] | None = None,
    time_limit: float | None = None,
    board: Board | None = None,
) -> list[Callable[[], VerificationReport]]:
    """``verify``'s tasks, one per design, with the C written under ``folder`` (which must
    outlive them). The plant's C starts compiling here, before a pool's workers fork (they
    wait for it): once, not once per worker."""
    from rftc.verification.checks.verify import verify_design
    from rftc.verification.experiments import paper_experiment
    from rftc.verification.harness.build import start_plant_object
    from rftc.verification.harness.files import write_tree

    on_board = None
    if board is not None:  # the board's rows (processor-in-the-loop), only when asked: QEMU and the toolchain
        from rftc.verification.checks.pil import board_checks

        on_board = (board, board_checks)

    for d in designs_to_verify(design):
        start_plant_object(verified_plant(d))
    tasks = []
    for d in designs_to_verify(design):
        if c_dir is not None and (c_dir / f"{d.name}.h").is_file():
            where, source = c_dir, f"from --c-dir {c_dir}"
        else:
            where, source = folder / d.name, "generated by rftc"
            write_tree(where, c_files[d.name] if c_files is not None and d.name in c_files else generate(d))
        reference, setup = at_settings(d, settings or {})
        exp = paper_experiment(reference.spec, experiment)
        tasks.append(functools.partial(verify_design, reference, where, source, exp, setup=setup, time_limit=time_limit, board=on_board))
    return tasks
