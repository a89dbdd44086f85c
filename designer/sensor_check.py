"""Is the rig's sensor coarse for this design? The count-level bandwidth criterion.

At a small error e the finite-time terms act like linear ones with an error-dependent
gain: ℓ_k·sig(e)^(kι+1) has the gain ℓ_k·|e|^(kι) of a linear observer term, and
c_1·sig(e)^ρ_1 the gain c_1·|e|^(ρ_1−1). A sensor does not let the loop see errors below
its resolution Δ (one count of an encoder; √12·σ for noise of standard deviation σ,
which has the rms of quantisation with that step), so the smallest errors the loop acts
on are about Δ, and there

- the observer behaves like a linear one with every pole scaled by Δ^ι: bandwidth
  Ω_o = ω_o·Δ^ι, with ω_o = ℓ_N^(1/N) the geometric mean of its poles' magnitudes;
- the law's position term behaves like a linear one with natural frequency
  Ω_c = (c_1·Δ^(ρ_1−1))^(1/n), with ω_c = c_1^(1/n).

The sensor is *coarse* for the design when both hold:

1. the observer's count-level gain is well above the linear observer's, Δ^ι > GAIN
   (the linear observer, ι = 0, has Δ^ι = 1 and never triggers: nothing amplifies small
   errors there);
2. at the count level the observer is faster than the law, R = Ω_o/Ω_c > RATIO: the
   estimate jitter it makes of the quantisation error is then not held by the law, and
   the loop chatters over several counts.

GAIN and RATIO are not derived: they are where rftc's sweeps of the bundled rig (ι, ω_o,
ω_c, ρ, 2^12…2^16 counts, 4 encoder offsets each) change from a median peak error of
0.7–2 counts to 2–30 counts (README "Sensors" states the comparison).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rftc.designer.design import Design
from rftc.designer.spec.model import Spec

GAIN = 1.5
RATIO = 0.9


@dataclass(frozen=True)
class CountLevel:
    """The count-level bandwidths of a design under a sensor of resolution Δ."""

    resolution: float  # Δ, the output's units
    observer_bandwidth: float  # Ω_o = ω_o·Δ^ι, rad/s
    law_bandwidth: float  # Ω_c = (c_1·Δ^(ρ_1−1))^(1/n), rad/s
    finite_time_observer: bool

    @property
    def ratio(self) -> float:
        return self.observer_bandwidth / self.law_bandwidth

    observer_gain: float  # Δ^ι: the observer's count-level gain over the linear observer's

    @property
    def coarse(self) -> bool:
        return self.finite_time_observer and self.observer_gain > GAIN and self.ratio > RATIO


def resolution(quantum: float | None, sigma: float | None) -> float | None:
    """Δ of an encoder step ``quantum`` and/or noise ``sigma`` (equal rms: Δ = √12·σ); None for an ideal sensor."""
    parts = [q * q for q in (quantum,) if q] + [12.0 * s * s for s in (sigma,) if s]
    return math.sqrt(sum(parts)) if parts else None


def count_level(design: Design, delta: float) -> CountLevel:
    """Ω_o, Ω_c and their ratio at an error of ``delta`` (> 0)."""
    if not delta > 0:
        raise ValueError("count_level: the resolution must be > 0")
    omega_o = float(design.ell[-1]) ** (1.0 / design.N)
    omega_o_count = omega_o * delta ** float(design.spec.observer.iota)
    c1, rho1 = float(design.c[0]), float(design.rho[0])
    omega_c_count = (c1 * delta ** (rho1 - 1.0)) ** (1.0 / design.n)
    return CountLevel(delta, omega_o_count, omega_c_count, design.spec.observer.iota != 0, delta ** float(design.spec.observer.iota))


def coarse_sensor_warning(design: Design, delta: float | None, sensor_words: str) -> str | None:
    """One line when the sensor is coarse for ``design`` (None for an ideal sensor or a fine one)."""
    if delta is None or design.is_linear:
        return None
    level = count_level(design, delta)
    if not level.coarse:
        return None
    return (
        f"rig.sensor: the {sensor_words} is coarse for this observer: at one count (Δ = {delta:.3g}) the finite-time observer's gain is "
        f"{level.observer_gain:.2f}× the linear one's (> {GAIN}) and its bandwidth {level.observer_bandwidth:.0f} rad/s against the law's "
        f"{level.law_bandwidth:.0f} rad/s (ratio {level.ratio:.2f} > {RATIO}); expect a peak error of several counts and a rough torque: "
        "bring ι toward 0, lower the observer bandwidth or raise the controller's, or run rftc tune"
    )


def sensor_resolution(spec: Spec) -> float | None:
    """Δ of the spec's rig sensor (None without a rig or with an ideal sensor)."""
    if spec.rig is None:
        return None
    sensor = spec.rig.sensor
    return resolution(sensor.quantum(spec.rig.encoder_span), sensor.noise_sigma())


def sensor_warning(design: Design) -> str | None:
    """:func:`coarse_sensor_warning` for the design's own ``[rig]`` sensor."""
    rig = design.spec.rig
    return None if rig is None else coarse_sensor_warning(design, sensor_resolution(design.spec), rig.sensor.describe())
