"""A multi-joint build's sensor robustness: peak error and roughness per joint vs encoder bits.

The single-joint section (``robustness.py``) for an arm: experiment 1 (offload) with every
joint read through its own encoder of 2^b counts per revolution, ``robustness.REALISATIONS``
draws of the joints' zero offsets per row (each joint its own draw, the same for the
design and its baseline: ``verification/joints_robustness.py``), median and quartiles per
joint, the half-count floor, the coarse-sensor criterion's verdict per joint (each joint's
own law and observer), and where the design is worse than its baseline. The build runs it
on its process pool, one task per variant, beside its own experiments (``joints_build``).

BITS are every other resolution of the single-joint table's 12…20: measured on the
bundled two-link arm, the design's peak error is above its baseline's at 2^12, its torque
rough from 2^14 (the single link's trap), and 2^16…2^20 show the peak error fall to the
ideal sensor's; 80 runs of ~0.05 s of CPU each (DESIGN.md §9). ``--sensor-realisations``
sets the realisations.
"""

from __future__ import annotations

import dataclasses
import math
import os
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from rftc.designer.joints import JointsDesign
from rftc.designer.sensor_check import count_level
from rftc.document import Section
from rftc.robustness import (
    FIGURE,
    SEED,
    BitsRow,
    Robustness,
    criterion_words,
    draw_panels,
    half_count_words,
    robustness_results,
    table_headers,
    table_rows,
    worse_bits,
    worse_words,
)
from rftc.sweep_stats import point_stats

if TYPE_CHECKING:
    from rftc.verification.pool import Pool

BITS = (12, 14, 16, 18, 20)
METRICS = ("peak_error", "roughness")  # what an arm run reports per joint


@dataclass(frozen=True)
class JointsRobustness:
    """Per joint, its table (a single-joint :class:`Robustness`), and every run's rows."""

    joints: tuple[Robustness, ...]
    rows: list[dict[str, object]]  # one per run and joint
    bits: tuple[int, ...]


def _variant(design: JointsDesign, variant: str, bits: tuple[int, ...], realisations: int) -> tuple[list[dict[str, object]], float]:
    from rftc.verification.joints_robustness import variant_rows

    start = _cpu()
    rows = variant_rows(design, variant, bits, realisations, SEED)
    return rows, _cpu() - start


def _cpu() -> float:
    """CPU seconds of this process and its finished children (the compiler): what a task
    costs whatever else the machine runs."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def submit(pool: Pool, design: JointsDesign, realisations: int, bits: tuple[int, ...] = BITS) -> list[Future[tuple[list[dict[str, object]], float]]]:
    """Start the section's runs on ``pool``: one task per variant (each compiles its C once,
    linking the plant's C compiled here first)."""
    from rftc.verification.joints_robustness import VARIANTS, prepare

    prepare(design)
    return [pool.submit(_variant, design, v, bits, realisations) for v in VARIANTS]


def gather(
    design: JointsDesign, futures: list[Future[tuple[list[dict[str, object]], float]]], realisations: int, bits: tuple[int, ...] = BITS
) -> JointsRobustness:
    """The table from the tasks :func:`submit` started."""
    done = [f.result() for f in futures]
    return table(design, [row for rows, _ in done for row in rows], realisations, bits, sum(s for _, s in done))


class Pending:
    """The section under way: its runs on ``pool`` (:func:`submit`), then, in a thread of
    this process while the caller runs its own study (whose loops are C called with the
    GIL released), the table, the section and its figure; :meth:`result` waits for them."""

    def __init__(self, pool: Pool, design: JointsDesign, realisations: int, names: tuple[str, str], bits: tuple[int, ...] = BITS) -> None:
        futures = submit(pool, design, realisations, bits)
        self._thread = ThreadPoolExecutor(1, thread_name_prefix="rftc-robustness")
        self._done = self._thread.submit(self._finish, design, futures, realisations, bits, names)

    @staticmethod
    def _finish(
        design: JointsDesign, futures: list[Future[tuple[list[dict[str, object]], float]]], realisations: int, bits: tuple[int, ...], names: tuple[str, str]
    ) -> tuple[JointsRobustness, Section, dict[str, bytes]]:
        rob = gather(design, futures, realisations, bits)
        return (rob, *joints_robustness_section(rob, names))

    def result(self) -> tuple[JointsRobustness, Section, dict[str, bytes]]:
        """The table, the report's section and its figure files."""
        try:
            return self._done.result()
        finally:
            self._thread.shutdown()


def table(design: JointsDesign, rows: list[dict[str, object]], realisations: int, bits: tuple[int, ...], seconds: float) -> JointsRobustness:
    """Per joint and resolution, the statistics of the design's and the baseline's runs
    (``seconds``: the runs' CPU time)."""
    from rftc.verification.plant_kinds import plant_kind

    kind = plant_kind(dataclasses.replace(design.spec.joints[0], rig=design.spec.rig))
    span = design.spec.rig.encoder_span
    runs = len({(r["point"], r["realisation"]) for r in rows})
    per_joint = []
    for j, joint in enumerate(design.joints):
        out = []
        for k, b in enumerate(bits):
            cell = [[r for r in rows if r["point"] == 2 * k + v and r["joint"] == j] for v in (0, 1)]
            level = count_level(joint, span / 2**b)  # Δ: one count of a noiseless encoder
            half = span / 2 ** (b + 1) * kind.output.scale
            out.append(BitsRow(b, point_stats(cell[0], METRICS), point_stats(cell[1], METRICS), level.coarse, level.ratio, half))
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
    from rftc.figures import _png, fixed_margins, plt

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
