"""Multi-joint designs (the paper's eqs. 18–20): J joints coupled through M0(q).

The plant is q̈ = M0(q)⁻¹·τ + ξ (eq. 19). Each joint j has its own observer (eq. 11) and
law (eq. 12) on the chain q̈_j = a_j + ξ_j with unit input gain: the law gives the
commanded acceleration v_j, the torque is τ = M0(q)·v, saturated per joint, and every
observer is fed the applied acceleration a = M0(q)⁻¹·τ_sat (eq. 20).

A spec states ``plant.joints = J`` and ``plant.inertia`` (M0) instead of
``plant.input_gain``; the sections ``[disturbance]``, ``[controller]``, ``[observer]``
hold for every joint, and ``[joint.<j>.<section>]`` (j = 0..J−1, as ``[[rig.joints]]``) overrides their keys for
joint j. Each joint is then parsed by today's :func:`~rftc.designer.spec.model.parse_spec`, so
every rule of a single-joint spec holds per joint; its errors name the joint
(``joint[1].observer.poles``). A spec without ``plant.joints`` is a single-joint spec and
parses exactly as before.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

from rftc.designer.design import Design, derive
from rftc.designer.errors import CheckFailed, SpecError
from rftc.designer.numbers import decimal_exponent, format_fraction, in_double_range, parse_number
from rftc.designer.rigs.arm_model import ArmParams
from rftc.designer.rigs.registry import Rig, parse_rig
from rftc.designer.spec.model import Spec, default_innovation_limit, parse_spec
from rftc.designer.spec.names import BASELINE_SUFFIX
from rftc.designer.spec.text import parse_toml, read_spec_text
from rftc.designer.table import Table

MAX_JOINTS = 8  # far beyond a planar arm; it bounds the J×J work of a malformed spec
#: the sections ``[joint.<j>]`` may override, key by key
JOINT_SECTIONS = ("disturbance", "controller", "observer")
#: the forms of ``plant.inertia``
INERTIA_KINDS = ("diagonal", "matrix", "model")
#: the value of ``plant.inertia`` that takes M0(q) from the rig's arm model
MODEL = "model"

Matrix = tuple[tuple[Fraction, ...], ...]


@dataclass(frozen=True)
class Inertia:
    """M0: a constant diagonal (decentralised), a constant SPD matrix, or the arm model at
    the measured q. ``matrix`` (J×J, exact) is None for ``model``."""

    kind: str
    matrix: Matrix | None

    def inverse(self) -> Matrix:
        """The exact inverse of a constant M0 (Gauss–Jordan in Fractions)."""
        if self.matrix is None:
            raise ValueError("M0 = model has no constant inverse")
        return _inverse(self.matrix)


@dataclass(frozen=True)
class JointsSpec:
    """A validated multi-joint design statement.

    ``joints[j]`` is joint j as a single-joint Spec with ψ0 = 1 (its input is the
    acceleration a_j); its ``controller.u_min``/``u_max`` bound the torque τ_j.
    """

    name: str
    joints: tuple[Spec, ...]
    inertia: Inertia
    rig: Rig | None
    source_sha256: str
    #: the nominal arm M0(q) is taken from when ``inertia.kind`` is ``model`` (from the rig)
    model: ArmParams | None = None

    @property
    def J(self) -> int:  # noqa: N802 - the paper's name
        return len(self.joints)

    @property
    def n(self) -> int:
        return self.joints[0].n

    @property
    def m(self) -> int:
        """Joint 0's m (the rig's view of a spec; each joint may have its own)."""
        return self.joints[0].m

    @property
    def ts(self) -> Fraction:
        return self.joints[0].ts

    @property
    def codegen(self) -> Any:
        return self.joints[0].codegen

    def linear_baseline(self) -> JointsSpec:
        """Every joint's linear GPIO/GPI twin (eq. 21), M0 unchanged."""
        name = self.name if self.name.endswith(BASELINE_SUFFIX) else f"{self.name}{BASELINE_SUFFIX}"
        joints = tuple(dataclasses.replace(j.linear_baseline(), name=name) for j in self.joints)
        return dataclasses.replace(self, name=name, joints=joints)

    def with_inertia(self, inertia: Inertia) -> JointsSpec:
        """The same design with another M0 (decentralised vs M0(q), the planted faults)."""
        return dataclasses.replace(self, inertia=inertia)


@dataclass(frozen=True)
class JointsDesign:
    """Every joint's Design (gains, powers, certificates) and M0."""

    spec: JointsSpec
    joints: tuple[Design, ...]

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def J(self) -> int:  # noqa: N802 - the paper's name
        return self.spec.J

    @property
    def n(self) -> int:
        return self.spec.n

    @property
    def is_linear(self) -> bool:
        return all(d.is_linear for d in self.joints)

    @property
    def certified(self) -> bool:
        return all(d.certified for d in self.joints)

    def require_certified(self, spec_path: str) -> JointsDesign:
        """This design, or CheckFailed (exit 1) naming the first joint that is not certified."""
        for j, d in enumerate(self.joints):
            if not d.certified:
                raise CheckFailed(f"{self.name}: joint[{j}] is not certified Hurwitz; run rftc design {spec_path}")
        return self

    def baseline(self) -> JointsDesign:
        return derive_joints(self.spec.linear_baseline())


def is_joints_document(data: dict[str, Any]) -> bool:
    """True when a parsed TOML document states ``plant.joints``: the multi-joint form."""
    plant = data.get("plant")
    return isinstance(plant, dict) and "joints" in plant


def _matrix_row(raw: object, field: str, size: int) -> tuple[Fraction, ...]:
    if not isinstance(raw, list) or len(raw) != size:
        raise SpecError(field, f"must be a list of {size} numbers", raw)
    return tuple(parse_number(v, f"{field}[{i}]") for i, v in enumerate(raw))


def _ldl_pivots(m: Matrix) -> list[Fraction]:
    """The pivots d_k of M = L·D·Lᵀ, exactly; all positive exactly when M is SPD."""
    size = len(m)
    a = [list(row) for row in m]
    pivots = []
    for k in range(size):
        pivots.append(a[k][k])
        if a[k][k] == 0:
            break
        for i in range(k + 1, size):
            f = a[i][k] / a[k][k]
            for j in range(k, size):
                a[i][j] -= f * a[k][j]
    return pivots


def _inverse(m: Matrix) -> Matrix:
    size = len(m)
    a = [list(row) + [Fraction(int(i == j)) for j in range(size)] for i, row in enumerate(m)]
    for k in range(size):
        pivot = next(i for i in range(k, size) if a[i][k] != 0)
        a[k], a[pivot] = a[pivot], a[k]
        p = a[k][k]
        a[k] = [v / p for v in a[k]]
        for i in range(size):
            if i != k and a[i][k] != 0:
                f = a[i][k]
                a[i] = [v - f * w for v, w in zip(a[i], a[k])]
    return tuple(tuple(row[size:]) for row in a)


def parse_inertia(raw: object, joints: int, field: str = "plant.inertia") -> Inertia:
    """``"model"``, J positive numbers (a diagonal) or J rows of J numbers (symmetric,
    positive definite, checked exactly)."""
    if raw == MODEL:
        return Inertia("model", None)
    if not isinstance(raw, list) or len(raw) != joints:
        raise SpecError(field, f'must be "model", a list of {joints} diagonal entries or {joints} rows of {joints} numbers', raw)
    if all(isinstance(row, list) for row in raw):
        m = tuple(_matrix_row(row, f"{field}[{i}]", joints) for i, row in enumerate(raw))
        for i in range(joints):
            for j in range(i):
                if m[i][j] != m[j][i]:
                    raise SpecError(f"{field}[{i}][{j}]", f"must equal {field}[{j}][{i}] (an inertia matrix is symmetric)", format_fraction(m[i][j]))
        if any(d <= 0 for d in _ldl_pivots(m)):
            raise SpecError(field, "must be positive definite (an inertia matrix is)")
        # the C holds M0^-1 as constants (a = M0^-1 tau): a near-singular M0 can invert past a double
        for i, row in enumerate(_inverse(m)):
            for j, v in enumerate(row):
                if not in_double_range(v):
                    raise SpecError(
                        field, f"must have an inverse a double can hold (entries within [1e-300, 1e300]); entry [{i}][{j}] is about 1e{decimal_exponent(v)}"
                    )
        return Inertia("matrix", m)
    diagonal = _matrix_row(raw, field, joints)
    for i, d in enumerate(diagonal):
        if d <= 0:
            raise SpecError(f"{field}[{i}]", "must be > 0 (a diagonal inertia is positive)", format_fraction(d))
    return Inertia("diagonal", tuple(tuple(d if i == j else Fraction(0) for j in range(joints)) for i, d in enumerate(diagonal)))


def _merged(shared: object, override: object) -> object:
    """A section of one joint: the shared keys, then the joint's; poles and gains are one
    slot (stating either in the override replaces the other)."""
    if not isinstance(shared, dict) or not isinstance(override, dict):
        return override if override is not None else shared
    out = dict(shared)
    if "poles" in override or "gains" in override:
        out.pop("poles", None)
        out.pop("gains", None)
    out.update(override)
    return out


def _joint_document(data: dict[str, Any], override: dict[str, Any], n: int) -> dict[str, Any]:
    doc: dict[str, Any] = {key: data[key] for key in ("name", "disturbance", "controller", "observer", "sampling", "codegen") if key in data}
    doc["plant"] = {"order": n, "input_gain": 1}
    for section in JOINT_SECTIONS:
        if section in override:
            doc[section] = _merged(doc.get(section), override[section])
    return doc


def _prefixed(error: SpecError, j: int) -> SpecError:
    return SpecError(f"joint[{j}].{error.field}", error.rule, error.value)


def parse_joints_spec(data: dict[str, Any], source_sha256: str = "") -> JointsSpec:
    """Validate a multi-joint document (``plant.joints`` present); SpecError on the first broken rule."""
    top = Table(data, "")
    plant = top.table("plant")
    joints = plant.integer("joints", minimum=1, maximum=MAX_JOINTS)
    n = plant.integer("order", minimum=1)
    if plant.has("input_gain"):
        raise SpecError("plant.input_gain", "must not be given with plant.joints: plant.inertia (M0) is the input gain of eq. (19)")
    inertia = parse_inertia(plant.raw("inertia"), joints)
    plant.finish()
    overrides = top.table("joint", required=False)
    per_joint: dict[int, dict[str, Any]] = {}
    if overrides is not None:
        for key in [str(j) for j in range(joints)]:
            overrides.raw(key, required=False)  # known: an unknown index's error lists 0..J-1
            if overrides.has(key):
                section = overrides.table(key)
                for s in JOINT_SECTIONS:
                    section.raw(s, required=False)
                section.finish()
                per_joint[int(key)] = data["joint"][key]
        overrides.finish()
    specs = []
    derived = []
    for j in range(joints):
        doc = _joint_document(data, per_joint.get(j, {}), n)
        observer = doc.get("observer")
        derived.append(not (isinstance(observer, dict) and "innovation_limit" in observer))
        try:
            specs.append(parse_spec(doc, source_sha256))
        except SpecError as error:
            raise _prefixed(error, j) from None
    for key in ("name", "disturbance", "controller", "observer", "sampling", "codegen", "rig"):
        top.raw(key, required=False)
    rig_table = top.table("rig", required=False)
    top.finish()
    rig = parse_rig(rig_table, n, specs[0].m) if rig_table is not None else None
    channels = getattr(rig, "channels", joints)
    if channels != joints:
        raise SpecError("rig.joints", f"must describe plant.joints = {joints} joints", channels)
    if inertia.kind == "model" and getattr(rig, "kind", None) != "arm":
        raise SpecError("plant.inertia", '"model" takes M0(q) from the arm model: it needs [rig] kind = "arm"', MODEL)
    if rig is not None:
        # the default limit is one span of the rig's sensor, as for one joint (issue 27): a
        # joint's own parse saw no [rig], so it took the rig-less default
        specs = [
            dataclasses.replace(s, observer=dataclasses.replace(s.observer, innovation_limit=default_innovation_limit(rig))) if d else s
            for s, d in zip(specs, derived, strict=True)
        ]
    return validate_joints(JointsSpec(name=specs[0].name, joints=tuple(specs), inertia=inertia, rig=rig, source_sha256=source_sha256, model=nominal_arm(rig)))


def validate_joints(spec: JointsSpec) -> JointsSpec:
    """The rules across joints (also after an override of codegen): ``spec`` unchanged.

    None is left: ``codegen`` is shared and each joint's parse checks it for that joint
    (``codegen.tunable`` against the joint's own poles, the scheme against the tunable list)."""
    return spec


def nominal_arm(rig: Rig | None) -> ArmParams | None:
    """The nominal arm of an ``arm`` rig (what M0 = model evaluates), else None."""
    nominal = getattr(rig, "nominal", None)
    return nominal() if callable(nominal) else None


def derive_joints(spec: JointsSpec) -> JointsDesign:
    """Derive every joint's design; a SpecError names the joint."""
    designs = []
    for j, s in enumerate(spec.joints):
        try:
            designs.append(derive(s))
        except SpecError as error:
            raise _prefixed(error, j) from None
    return JointsDesign(spec, tuple(designs))


def parse_any(data: dict[str, Any], source_sha256: str = "") -> Spec | JointsSpec:
    """A single-joint Spec, or a JointsSpec when the document states ``plant.joints``."""
    return parse_joints_spec(data, source_sha256) if is_joints_document(data) else parse_spec(data, source_sha256)


def parse_any_text(text: str, where: str = "spec") -> Spec | JointsSpec:
    """:func:`parse_any` of a TOML text."""
    return parse_any(parse_toml(text, where), hashlib.sha256(text.encode()).hexdigest())


def load_any_spec(path: str | Path) -> Spec | JointsSpec:
    """Read a spec file of either form."""
    return parse_any_text(read_spec_text(path), str(path))
