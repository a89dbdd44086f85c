"""``rftc design`` for a multi-joint spec: every joint's summary (or JSON), and M0."""

from __future__ import annotations

import json

from rftc.designer.errors import EXIT_CHECK_FAILED, EXIT_OK
from rftc.designer.joints import JointsDesign
from rftc.designer.numbers import format_fraction as ff
from rftc.designer.serialize import design_to_dict
from rftc.designer.summary import format_summary


def inertia_words(design: JointsDesign) -> str:
    """M0 as ``rftc design`` prints it."""
    inertia = design.spec.inertia
    if inertia.kind == "model" or inertia.matrix is None:
        return "M0(q) = the rig's arm model at the measured q"
    rows = "; ".join(", ".join(ff(v) for v in row) for row in inertia.matrix)
    return f"M0 = [{rows}] ({inertia.kind}, constant)"


def joints_design_command(design: JointsDesign, as_json: bool) -> int:
    """Print the design; exit 1 when a joint is not certified."""
    if as_json:
        inertia = design.spec.inertia
        out = {
            "name": design.name,
            "joints": design.J,
            "certified": design.certified,
            "inertia": {"kind": inertia.kind, "matrix": None if inertia.matrix is None else [[ff(v) for v in row] for row in inertia.matrix]},
            "per_joint": [design_to_dict(d) for d in design.joints],
        }
        print(json.dumps(out, indent=2, ensure_ascii=False))
    else:
        print(f"{design.name}: {design.J} joints coupled through M0 (eq. 20); {inertia_words(design)}")
        for j, d in enumerate(design.joints):
            print(f"\njoint[{j}] (unit input gain: the law's output is the commanded acceleration)")
            print(format_summary(d))
    return EXIT_OK if design.certified else EXIT_CHECK_FAILED
