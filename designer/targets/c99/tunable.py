"""What ``codegen.tunable`` adds to the C99 templates: the shape ``c99`` renders and
``c99_tune`` fills, apart from both so that ``c99_tune`` need not import ``c99``."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TunableC:
    """What ``codegen.tunable`` adds to the templates (``c99_tune``); all empty when it is off."""

    defines: list[str]
    declarations: list[str]
    init_lines: list[str]
    functions: list[str]
    observer_param: str
    law_param: str
    law_arg: str


TUNABLE_OFF = TunableC([], [], [], [], "", "", "")
