"""A multi-joint spec at run-time settings of its ``codegen.tunable`` parameters (``rftc
verify --set`` for J joints): the spec a regeneration at those values would read, and
the setters of the generated C (``NAME_set_j<j>_<section>_<parameter>``) that give them.

A key names the joint as the spec does: ``joint.<j>.<section>.<parameter>`` sets joint
j's (``joint.1.observer.bandwidth``, as ``[joint.1.observer]``); ``<section>.<parameter>``
without a joint sets every joint's, as a key of the shared ``[observer]`` does. A joint
named twice, once alone and once through the shared key, is an error.
"""

from __future__ import annotations

import dataclasses
import re
from fractions import Fraction

from rftc.designer.errors import SpecError
from rftc.designer.joints import JointsSpec
from rftc.designer.spec.at import at_values
from rftc.designer.targets.c99.joints_tune import setter_name
from rftc.designer.tunable import value_in_c

_KEY = re.compile(r"joint\.(0|[1-9][0-9]?)\.(.+)")


def per_joint_settings(spec: JointsSpec, settings: dict[str, Fraction]) -> list[dict[str, Fraction]]:
    """``settings`` split by joint: entry j holds joint j's ``{parameter: value}``.
    SpecError naming the key for an unknown joint or a joint set twice; the parameter
    names are checked by :func:`joints_at_values`."""
    out: list[dict[str, Fraction]] = [{} for _ in spec.joints]
    for key, value in settings.items():
        found = _KEY.fullmatch(key)
        if found is None:
            targets, parameter = range(spec.J), key
        else:
            j, parameter = int(found.group(1)), found.group(2)
            if j >= spec.J:
                raise SpecError("--set", f"must name a joint 0..{spec.J - 1} (joint.<j>.<section>.<parameter>)", key)
            targets = range(j, j + 1)
        for j in targets:
            if parameter in out[j]:
                raise SpecError("--set", f"must set joint {j}'s {parameter} once (joint.{j}.{parameter} or {parameter} for every joint)", key)
            out[j][parameter] = value
    return out


def joints_at_values(spec: JointsSpec, settings: dict[str, Fraction]) -> tuple[JointsSpec, tuple[tuple[str, float], ...]]:
    """(``spec`` with each joint's tunable parameters at ``settings``, the setter calls
    that give the generated C those values): each value as the C receives it, the nearest
    double (float), on both sides. SpecError as :func:`~rftc.designer.spec.at.at_values`."""
    scalar = spec.joints[0].codegen.scalar
    joints, calls = [], []
    for j, (joint, mine) in enumerate(zip(spec.joints, per_joint_settings(spec, settings))):
        exact = {p: value_in_c(v, scalar) for p, v in mine.items()}
        try:
            joints.append(at_values(joint, exact))
        except SpecError as error:
            raise SpecError(error.field, f"joint {j}: {error.rule}", error.value) from None
        calls += [(setter_name(spec.name, j, p), float(v)) for p, v in exact.items()]
    return dataclasses.replace(spec, joints=tuple(joints)), tuple(calls)
