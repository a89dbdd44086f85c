"""``rftc build``'s sensor robustness: peak error and roughness vs encoder bits, design and baseline.

Experiment 1 with the generated C in the loop (the sweep engine, every core) for
encoders of 2^12 … 2^20 counts, REALISATIONS encoder zero offsets each, the design and
its linear baseline under the same offsets. Reported as median and quartiles, with the
half-count floor beside them (span/2^(b+1) in the output's display unit: 180°/2^b for the
manipulator's revolution) and the coarse-sensor criterion's verdict per row. Words and
units are the rig kind's.

A multi-joint design (J > 1) gets the same table per joint: every joint read through its
own encoder, :data:`JOINTS_BITS`, each joint its own draw of the offsets (the same for the
design and its baseline; ``sweep_runs.arm_variant_rows``), median and quartiles per joint, the
coarse-sensor criterion per joint's law and observer; ``rftc build`` runs it on its pool, one
task per variant, beside its own experiments (:class:`Pending`).
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING, Any

from rftc.designer.design import Design
from rftc.designer.joints import JointsDesign
from rftc.designer.sensor_check import count_level, sensor_resolution
from rftc.output.figures import _png, fixed_margins, plt
from rftc.reporting.defaults import REALISATIONS
from rftc.reporting.document import Section
from rftc.sweeps.engine import SweepProgress, Work, batch_size, dask_client, run_work, run_work_on_pool
from rftc.sweeps.plan import PointSpec, build_point
from rftc.sweeps.stats import by_point, point_stats
from rftc.verification.experiments import arm_kind
from rftc.verification.studies.sweep_runs import ARM_VARIANTS, arm_variant_rows, prepare_arm_encoders

if TYPE_CHECKING:
    from rftc.verification.plants.model import PlantKind
    from rftc.verification.pool import Pool

BITS = tuple(range(12, 21))
SEED = 0
FIGURE = "figures/sensor_robustness.png"


@dataclass(frozen=True)
class BitsRow:
    bits: int
    design: dict[str, Any]  # point_stats of the design's runs
    baseline: dict[str, Any]
    coarse: bool  # the criterion's verdict for the design at this encoder
    ratio: float
    half_count: float  # in the display unit of the kind's output


@dataclass(frozen=True)
class Robustness:
    rows: tuple[BitsRow, ...]
    realisations: int
    seconds: float
    runs: int
    kind: PlantKind
    span: float  # what an encoder's 2^b counts cover, model units


def _points(spec_text: str, bits: tuple[int, ...]) -> list[tuple[int, str, PointSpec]]:
    base = tomllib.loads(spec_text)
    sensor = dict(base.get("rig", {}).get("sensor", {}))
    out = []
    for b in bits:
        table = {"kind": "encoder", "bits": b, **({"delay": sensor["delay"]} if "delay" in sensor else {})}
        for variant in ("design", "peer"):  # peer: what Design.baseline() compares against
            index = len(out)
            out.append((b, variant, build_point(index, base, {"rig.sensor": table, "variant": variant})))
    return out


@dataclass(frozen=True)
class Plan:
    """The table's runs: the points (bits, variant, point) and the sweep's work over them."""

    points: list[tuple[int, str, PointSpec]]
    work: Work
    batch: int
    realisations: int


def plan(design: Design, spec_text: str, realisations: int = REALISATIONS, bits: tuple[int, ...] = BITS) -> Plan:
    from rftc.verification.experiments import paper_experiment, sample_count

    points = _points(spec_text, bits)
    specs = [p for _, _, p in points]
    work = Work(specs, {p.index: list(range(realisations)) for p in specs}, 1, SEED)
    samples = sample_count(paper_experiment(design.spec, 1).duration, design.spec.ts)
    return Plan(points, work, batch_size(samples, realisations), realisations)


def table(design: Design, plan: Plan, rows: list[dict[str, object]], seconds: float) -> Robustness:
    """The table from every run's row (any order)."""
    from rftc.verification.plants.kinds import plant_kind

    groups = by_point(rows)
    out = []
    kind = plant_kind(design.spec)
    assert design.spec.rig is not None
    span = design.spec.rig.encoder_span
    for i in range(0, len(plan.points), 2):
        b = plan.points[i][0]
        delta = sensor_resolution(plan.points[i][2].spec)
        assert delta is not None
        level = count_level(design, delta)
        half = span / 2 ** (b + 1) * kind.output.scale
        out.append(BitsRow(b, point_stats(groups[i]), point_stats(groups[i + 1]), level.coarse, level.ratio, half))
    return Robustness(tuple(out), plan.realisations, seconds, len(rows), kind, span)


def sensor_robustness(
    design: Design,
    spec_text: str,
    realisations: int = REALISATIONS,
    bits: tuple[int, ...] = BITS,
    scheduler: str | None = None,
    progress: Callable[[str], None] = lambda _m: None,
    pool: Pool | None = None,
) -> Robustness:
    """Run the table's experiment and gather its statistics: on ``pool`` when given, else on
    Dask (``scheduler`` or a local cluster). ``rftc build`` interleaves the same plan with
    its other tasks on its pool instead (build_command.produce)."""
    runs = plan(design, spec_text, realisations, bits)
    rows_out: list[dict[str, object]] = []
    bar = SweepProgress(runs.work.runs, 0, "sensor robustness", stream=_Forward(progress))  # type: ignore[arg-type]

    def take(rows: list[dict[str, object]]) -> None:
        rows_out.extend(rows)
        bar.update(rows)

    if pool is not None:
        run_work_on_pool(pool, runs.work, take, runs.batch)
    else:
        with dask_client(scheduler) as client:
            run_work(client, runs.work, take, runs.batch)
    return table(design, runs, rows_out, bar.seconds)


def half_count_words(rob: Robustness) -> str:
    """Half a count as a formula in b: "180°/2^b" for a revolution shown in degrees."""
    out = rob.kind.output
    return f"{rob.span * out.scale / 2:g}{out.inline}/2^b"


def robustness_results(rob: Robustness) -> dict[str, Any]:
    """The section's numbers for results.json."""
    return {
        "experiment": 1,
        "realisations": rob.realisations,
        "seed": SEED,
        "runs": rob.runs,
        "seconds": rob.seconds,
        "rows": [
            {
                "bits": r.bits,
                f"half_count{rob.kind.output.key_suffix}": r.half_count,
                "design": r.design,
                "baseline": r.baseline,
                "criterion_ratio": r.ratio,
                "criterion_coarse": r.coarse,
            }
            for r in rob.rows
        ],
    }


class _Forward:
    """A text stream that hands each progress line to a callback."""

    def __init__(self, sink: Callable[[str], None]) -> None:
        self.sink = sink

    def write(self, text: str) -> None:
        if text.strip():
            self.sink(text.strip())

    def flush(self) -> None:
        pass


def _cell(stats: dict[str, Any], metric: str, digits: int = 3) -> str:
    s = stats[metric]
    if s["median"] is None:
        return "diverged"
    return f"{s['median']:.{digits}g} [{s['q1']:.{digits}g}, {s['q3']:.{digits}g}]"


def robustness_figure(rob: Robustness, names: tuple[str, str]) -> bytes:
    fig, (ax_e, ax_r) = plt.subplots(1, 2, figsize=(11, 4))
    draw_panels(ax_e, ax_r, rob, names)
    title = f"Experiment 1 with an encoder: median (line) and quartiles (band) over {rob.realisations} encoder offsets"
    # wgap: a log axis spanning less than a decade labels its minor ticks too ("2×10⁻¹")
    fixed_margins(fig, left=0.8, right=0.15, top=0.5, bottom=0.6, wgap=0.95, title=title)
    return _png(fig)


def draw_panels(ax_e: Any, ax_r: Any, rob: Robustness, names: tuple[str, str], title: str = "") -> None:
    """Peak error (with the half-count floor) on ``ax_e`` and roughness on ``ax_r`` vs bits."""
    bits = [r.bits for r in rob.rows]
    for key, name, color in (("design", names[0], "tab:blue"), ("baseline", names[1], "tab:orange")):
        for ax, metric in ((ax_e, "peak_error"), (ax_r, "roughness")):
            stats = [getattr(r, key)[metric] for r in rob.rows]
            med = [math.nan if s["median"] is None else s["median"] for s in stats]
            q1 = [math.nan if s["q1"] is None else s["q1"] for s in stats]
            q3 = [math.nan if s["q3"] is None else s["q3"] for s in stats]
            ax.plot(bits, med, "o-", color=color, ms=3, label=name)
            ax.fill_between(bits, q1, q3, color=color, alpha=0.2, lw=0)
    out = rob.kind.output
    ax_e.plot(bits, [r.half_count for r in rob.rows], "k:", lw=1, label=f"half a count, {half_count_words(rob)}")
    for ax, ylabel in ((ax_e, out.label("peak |e| over the band window")), (ax_r, "roughness rms(Δu)/rms(u)")):
        if _has_positive(ax):
            ax.set_yscale("log")
        else:  # every run diverged: nothing to put on a log axis
            ax.text(0.5, 0.5, "every run diverged", transform=ax.transAxes, ha="center", va="center")
        ax.set_xlabel(f"encoder bits b (2^b {rob.kind.encoder_counts})")
        ax.set_ylabel(ylabel)
        ax.set_xticks(bits)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
        if title:
            ax.set_title(title, fontsize=9)


def _has_positive(ax: Any) -> bool:
    """Whether some line on ``ax`` has a finite value above 0 (a log axis needs one)."""
    for line in ax.get_lines():
        if any(math.isfinite(v) and v > 0 for v in map(float, line.get_ydata())):
            return True
    return False


def robustness_figures(rob: Robustness, names: tuple[str, str]) -> dict[str, Callable[[], bytes]]:
    """The section's figure as a job (path -> the call that draws it): the build draws it on
    its pool as soon as the last row is in."""
    return {FIGURE: partial(robustness_figure, rob, names)}


def robustness_section(rob: Robustness, design: Design, names: tuple[str, str]) -> Section:
    """The section (its figure: ``robustness_figures``)."""
    sec = Section("Sensor robustness", "sensor-robustness")
    sec.para(
        f"Experiment 1 with an encoder of 2^b {rob.kind.encoder_counts} in place of the rig's sensor, the generated C in the loop, "
        f"{rob.realisations} realisations of the encoder's zero offset (uniform over one count, the same for both designs) per row: "
        f"{rob.runs} runs in {rob.seconds:.1f} s. A quantised loop is chaotic (a 1e-16 change moves a count edge and two runs part ways), "
        f"so every number is a median over the realisations, with the quartiles in brackets. Half a count, {half_count_words(rob)}, is the "
        "practical floor of the peak error."
    )
    sec.para(peer_words(design, names[1]))
    sec.table(table_headers(rob, names), table_rows(rob), "Peak error and roughness vs encoder resolution, median [q1, q3]")
    tuned = design.compared_with_tuned_peer
    sec.para(worse_words(rob, peer="the tuned linear design's" if tuned else "its paper-gains linear baseline's", tune=not tuned))
    sec.para(criterion_words(rob))
    sec.figure(FIGURE, "Peak error (left, with the half-count floor) and roughness (right) vs encoder bits, design and baseline.")
    return sec


def table_headers(rob: Robustness, names: tuple[str, str]) -> list[str]:
    return [
        "bits",
        rob.kind.output.label("half count"),
        rob.kind.output.label(f"{names[0]} peak |e|"),
        rob.kind.output.label(f"{names[1]} peak |e|"),
        "baseline / design",
        f"{names[0]} roughness",
        f"{names[1]} roughness",
        "criterion R",
    ]


def table_rows(rob: Robustness) -> list[list[object]]:
    """One row per resolution: medians [quartiles], the peak ratio, the criterion's R and verdict."""
    rows: list[list[object]] = []
    for r in rob.rows:
        d, b = r.design["peak_error"]["median"], r.baseline["peak_error"]["median"]
        ratio = f"{b / d:.2g}" if d and b else "–"
        rows.append(
            [
                r.bits,
                f"{r.half_count:.3g}",
                _cell(r.design, "peak_error"),
                _cell(r.baseline, "peak_error"),
                ratio,
                _cell(r.design, "roughness"),
                _cell(r.baseline, "roughness"),
                f"{r.ratio:.2f}" + (" coarse" if r.coarse else ""),
            ]
        )
    return rows


def worse_bits(rob: Robustness, metric: str = "peak_error") -> list[int]:
    """The resolutions where the design's median ``metric`` is above its baseline's (a
    diverged median counts as infinite)."""
    return [r.bits for r in rob.rows if (r.design[metric]["median"] or math.inf) > (r.baseline[metric]["median"] or math.inf)]


def peer_words(design: Design, name: str) -> str:
    """What the section compares against: the tuned linear peer of ``[comparison]``, or the
    paper's untuned gains, said plainly."""
    if design.compared_with_tuned_peer:
        return (
            f"The comparison, {name}, is the linear GPIO/GPI design that rftc tune tuned for this spec's sensor (the spec's [comparison]), "
            "tuned with the same budget as the finite-time design: the column says what a tuned linear design does at each resolution."
        )
    return (
        f"The comparison, {name}, is the linear GPIO/GPI design with the spec's own poles: the paper's untuned gains, never tuned for "
        "these encoders, so it is not the best linear design for them. `rftc tune SPEC --sensor encoder:BITS` tunes the finite-time and "
        "the linear family with the same budget and writes the tuned linear peer into the spec's [comparison]."
    )


def worse_words(rob: Robustness, lead: str = "", tune: bool = True, peer: str = "its linear baseline's") -> str:
    """Where the design's median peak error is above its comparison's (``peer``), or that it is
    nowhere; ``lead`` (e.g. "Joint 1: ") before it, the pointer to ``rftc tune`` when ``tune``."""
    worse = worse_bits(rob)
    if worse:
        text = (
            f"With {', '.join(f'2^{b}' for b in worse)} counts the design's median peak error is larger than {peer}: "
            "with such an encoder the finite-time design is worse than the linear one."
            + (" `rftc tune SPEC --sensor encoder:BITS` searches for a design that holds." if tune else "")
        )
    else:
        short = peer.replace("its linear baseline's", "its baseline's")
        text = f"At every resolution in the table the design's median peak error is below {short}."
    return lead + (text[0].lower() + text[1:] if lead else text)


def criterion_words(rob: Robustness) -> str:
    """The coarse-sensor criterion's verdicts over the table's rows."""
    warned = [r.bits for r in rob.rows if r.coarse]
    return (
        "The coarse-sensor criterion (README, Sensors) "
        + (f"flags {', '.join(f'2^{b}' for b in warned)} counts" if warned else "flags none of these encoders")
        + "; R is the ratio of the observer's to the law's bandwidth at one count."
    )


#: a multi-joint table's rows: every other resolution of the single-joint 12…20 (measured on the
#: bundled arm: the design's peak error above its baseline's at 2^12, its torque rough from 2^14,
#: 2^16…2^20 the peak error falling to the ideal sensor's; 80 runs of ~0.05 s of CPU, DESIGN.md §9)
JOINTS_BITS = (12, 14, 16, 18, 20)
JOINT_METRICS = ("peak_error", "roughness")  # what an arm run reports per joint


@dataclass(frozen=True)
class JointsRobustness:
    """Per joint, its table (a single-joint :class:`Robustness`), and every run's rows."""

    joints: tuple[Robustness, ...]
    rows: list[dict[str, object]]  # one per run and joint
    bits: tuple[int, ...]


def _variant(design: JointsDesign, variant: str, bits: tuple[int, ...], realisations: int) -> tuple[list[dict[str, object]], float]:
    start = _cpu()
    rows = arm_variant_rows(design, variant, bits, realisations, SEED)
    return rows, _cpu() - start


def _cpu() -> float:
    """CPU seconds of this process and its finished children (the compiler): what a task
    costs whatever else the machine runs."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def joints_submit(
    pool: Pool, design: JointsDesign, realisations: int, bits: tuple[int, ...] = JOINTS_BITS
) -> list[Future[tuple[list[dict[str, object]], float]]]:
    """Start the section's runs on ``pool``: one task per variant (each compiles its C once,
    linking the plant's C compiled here first)."""
    prepare_arm_encoders(design)
    return [pool.submit(_variant, design, v, bits, realisations) for v in ARM_VARIANTS]


def joints_gather(
    design: JointsDesign, futures: list[Future[tuple[list[dict[str, object]], float]]], realisations: int, bits: tuple[int, ...] = JOINTS_BITS
) -> JointsRobustness:
    """The table from the tasks :func:`submit` started."""
    done = [f.result() for f in futures]
    return joints_table(design, [row for rows, _ in done for row in rows], realisations, bits, sum(s for _, s in done))


class Pending:
    """The section under way: its runs on ``pool`` (:func:`submit`), then, in a thread of
    this process while the caller runs its own study (whose loops are C called with the
    GIL released), the table, the section and its figure; :meth:`result` waits for them."""

    def __init__(self, pool: Pool, design: JointsDesign, realisations: int, names: tuple[str, str], bits: tuple[int, ...] = JOINTS_BITS) -> None:
        futures = joints_submit(pool, design, realisations, bits)
        self._thread = ThreadPoolExecutor(1, thread_name_prefix="rftc-robustness")
        self._done = self._thread.submit(self._finish, design, futures, realisations, bits, names)

    @staticmethod
    def _finish(
        design: JointsDesign, futures: list[Future[tuple[list[dict[str, object]], float]]], realisations: int, bits: tuple[int, ...], names: tuple[str, str]
    ) -> tuple[JointsRobustness, Section, dict[str, bytes]]:
        rob = joints_gather(design, futures, realisations, bits)
        return (rob, *joints_robustness_section(rob, names))

    def result(self) -> tuple[JointsRobustness, Section, dict[str, bytes]]:
        """The table, the report's section and its figure files."""
        try:
            return self._done.result()
        finally:
            self._thread.shutdown()


def joints_table(design: JointsDesign, rows: list[dict[str, object]], realisations: int, bits: tuple[int, ...], seconds: float) -> JointsRobustness:
    """Per joint and resolution, the statistics of the design's and the baseline's runs
    (``seconds``: the runs' CPU time)."""
    kind = arm_kind(design)
    span = design.spec.rig.encoder_span
    runs = len({(r["point"], r["realisation"]) for r in rows})
    per_joint = []
    for j, joint in enumerate(design.joints):
        out = []
        for k, b in enumerate(bits):
            cell = [[r for r in rows if r["point"] == 2 * k + v and r["joint"] == j] for v in (0, 1)]
            level = count_level(joint, span / 2**b)  # Δ: one count of a noiseless encoder
            half = span / 2 ** (b + 1) * kind.output.scale
            out.append(BitsRow(b, point_stats(cell[0], JOINT_METRICS), point_stats(cell[1], JOINT_METRICS), level.coarse, level.ratio, half))
        per_joint.append(Robustness(tuple(out), realisations, seconds, runs, kind, span))
    return JointsRobustness(tuple(per_joint), rows, bits)


def joints_robustness_results(rob: JointsRobustness) -> dict[str, Any]:
    """The section's numbers for results.json: per joint the single-joint entry's rows, and every run's row."""
    first = robustness_results(rob.joints[0])
    head = {k: first[k] for k in ("experiment", "realisations", "seed", "runs")}

    def clean(v: object) -> object:
        return None if isinstance(v, float) and not math.isfinite(v) else v

    return {
        **head,
        "cpu_seconds": rob.joints[0].seconds,
        "bits": list(rob.bits),
        "joints": [{"joint": j, "rows": robustness_results(r)["rows"]} for j, r in enumerate(rob.joints)],
        "per_run": [{k: clean(v) for k, v in row.items() if k not in ("point", "certified")} for row in rob.rows],
    }


def rougher_words(rob: Robustness) -> str:
    """Where the design's median torque roughness is above its baseline's."""
    rough = worse_bits(rob, "roughness")
    if not rough:
        return "The design's median torque roughness is at or below its baseline's at every resolution in the table."
    return f"The design's median torque roughness is above its baseline's with {', '.join(f'2^{b}' for b in rough)} counts."


def joints_robustness_figure(rob: JointsRobustness, names: tuple[str, str]) -> bytes:
    fig, axes = plt.subplots(len(rob.joints), 2, figsize=(11, 3.6 * len(rob.joints)), squeeze=False)
    for j, r in enumerate(rob.joints):
        draw_panels(axes[j, 0], axes[j, 1], r, names, f"joint {j}")
    title = f"Experiment 1, every joint with its own encoder: median (line) and quartiles (band) over {rob.joints[0].realisations} draws of the offsets"
    # gaps: each panel's own title above it and its bits label below; wgap as robustness_figure's
    fixed_margins(fig, left=0.8, right=0.15, top=0.6, bottom=0.6, hgap=0.95, wgap=0.95, title=title)
    return _png(fig)


def joints_robustness_section(rob: JointsRobustness, names: tuple[str, str]) -> tuple[Section, dict[str, bytes]]:
    first = rob.joints[0]
    sec = Section("Sensor robustness", "sensor-robustness")
    sec.para(
        f"Experiment 1 (offload) with every joint read through its own encoder of 2^b {first.kind.encoder_counts} in place of the rig's sensor, "
        f"the generated C in the loop, {first.realisations} realisations of the encoders' zero offsets per row (each joint its own draw, "
        f"uniform over one count; the same offsets for both designs): {first.runs} runs, {first.seconds:.1f} s of CPU. "
        "A quantised loop is chaotic (a 1e-16 change moves a count edge and two runs part ways), so every number is a median over the "
        f"realisations, with the quartiles in brackets. Half a count, {half_count_words(first)}, is the practical floor of the peak error. "
        f"Rows 2^{', 2^'.join(map(str, rob.bits))}: `--sensor-realisations K` sets the realisations (README, Multi-joint designs)."
    )
    for j, r in enumerate(rob.joints):
        sec.table(table_headers(r, names), table_rows(r), f"Joint {j}: peak error and roughness vs encoder resolution, median [q1, q3]")
        sec.para(f"{worse_words(r, f'Joint {j}: ', tune=False)} {rougher_words(r)} {criterion_words(r)}")
    sec.figure(FIGURE, "Per joint, peak error (left, with the half-count floor) and roughness (right) vs encoder bits, design and baseline.")
    return sec, {FIGURE: joints_robustness_figure(rob, names)}
