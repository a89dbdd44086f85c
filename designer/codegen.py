"""Design -> {file name: text}: the artifacts of a design, rendered by a target.

The targets (``rftc.designer.targets``) own everything about their output language; this
module only looks one up and renders its templates with its context.
"""

from __future__ import annotations

from rftc.designer.design import Design
from rftc.designer.joints import JointsDesign
from rftc.designer.targets import get_joint_target, get_target
from rftc.designer.templating import render


def generate_joint_files(design: JointsDesign, target: str = "c99") -> dict[str, str]:
    """The files of a multi-joint design for ``target`` (its ``JointTarget``: c99's is
    ``rftc.designer.targets.c99.joints``); a target without one is a SpecError (exit 2)."""
    chosen = get_joint_target(target)
    context = chosen.context(design)
    return {out.format(name=design.name): render(f"{chosen.templates}/{tpl}", template=tpl, **context) for tpl, out in chosen.artifacts}


def generate_files(design: Design | JointsDesign, target: str = "c99") -> dict[str, str]:
    """Render every artifact of ``design`` for ``target``: {file name: text}, deterministic.

    Parameters
    ----------
    design : Design or JointsDesign
        A derived design (``rftc.designer.design.derive``, ``rftc.designer.joints.derive_joints``).
    target : str
        A name of ``rftc.designer.targets.target_names()``; any other is a SpecError (exit 2).

    Returns
    -------
    dict of str to str
        File name -> text, in the order the target lists its artifacts.

    Examples
    --------
    >>> from rftc.designer.design import derive
    >>> from rftc.designer.spec.model import load_spec
    >>> files = generate_files(derive(load_spec("examples/paper-manipulator.toml")))
    >>> list(files)
    ['paper.h', 'paper.c', 'example_main.c', 'Makefile', 'CMakeLists.txt']
    >>> files["paper.c"].count("paper_pow_(")  # the libm wrapper's definition, then its 3 calls
    4
    """
    if isinstance(design, JointsDesign):
        return generate_joint_files(design, target)
    chosen = get_target(target)
    context = chosen.context(design)
    return {out.format(name=design.name): render(f"{chosen.templates}/{tpl}", template=tpl, **context) for tpl, out in chosen.artifacts}
