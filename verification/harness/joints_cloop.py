"""C in the loop for multi-joint controllers: the generated ``NAME_step`` and the arm
plant's CasADi-generated RK4 step (``verification/plants/arm.py``) in one C loop.

Each joint reads through the rig's sensor (the plant's ``rftc_sensor``, one draw of ν per
joint and sample, the delay line of ``cdriver``). The same plant step, called from Python,
closes the reference's loop (:func:`reference_arm_loop`, ideal sensor), so with an ideal
sensor the two loops differ only in the controller.
"""

from __future__ import annotations

import ctypes
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rftc.designer.joints import JointsDesign
from rftc.designer.templating import render
from rftc.verification.harness.build import compile_shared, plant_object
from rftc.verification.harness.joints import controller_folder
from rftc.verification.plants.model import Plant, plant_functions


@dataclass(frozen=True)
class ArmRun:
    """x (K×2J, interleaved q_j, q̇_j at each sample), τ (K×J), r (K×J×(n+1)), the wall
    time of the loop proper, and the readings y (K×J)."""

    x: np.ndarray
    tau: np.ndarray
    r: np.ndarray
    seconds: float
    y: np.ndarray  # K×J, what each joint's controller read (the sensor's output)

    @property
    def q(self) -> np.ndarray:
        return self.x[:, 0::2]

    @property
    def error(self) -> np.ndarray:
        return self.q - self.r[:, :, 0]


def compile_loop(files: dict[str, str], design: JointsDesign, plant: Plant, folder: Path, setup: tuple[tuple[str, float], ...] = ()) -> Path:
    """The controller's C (``files``) and the plant's in one shared object in ``folder``, not loaded;
    ``setup``: (setter, value) calls of a ``codegen.tunable`` C made after init (``rftc verify --set``)."""
    with controller_folder(files, design, folder, "rftc-jloop-") as root:
        name = design.name
        obj, plant_dir = plant_object(plant.model)  # the plant's C, compiled once per model and process
        driver = render("harness/joints_driver.c.jinja", p=name, u=name.upper(), channels=design.J, delay=plant.model.sensor.delay, setup=setup)
        (root / "rftc_jdriver.c").write_text(driver)
        return compile_shared([root / f"{name}.c", obj, root / "rftc_jdriver.c"], [root, plant_dir], root / f"libloop_{name}.so")


class JointsCLoop:
    """A compiled loop of one controller's C and one plant model."""

    def __init__(self, files: dict[str, str], design: JointsDesign, plant: Plant, folder: Path | None = None) -> None:
        """Compile and load; in ``folder`` when given (kept), else in a temporary folder
        removed once the library is loaded (a loaded library outlives its file)."""
        with controller_folder(files, design, folder, "rftc-jloop-") as root:
            self._load(compile_loop(files, design, plant, root), design, plant)

    @classmethod
    def load(cls, path: Path, design: JointsDesign, plant: Plant) -> JointsCLoop:
        """The loop compiled by :func:`compile_loop` into ``path`` (``rftc verify`` loads it in children)."""
        loop = cls.__new__(cls)
        loop._load(path, design, plant)
        return loop

    def _load(self, path: Path, design: JointsDesign, plant: Plant) -> None:
        self.lib = ctypes.CDLL(str(path))
        self.plant, self.J = plant, design.J
        dp = ctypes.POINTER(ctypes.c_double)
        self.fn = self.lib.rftc_joints_loop
        self.fn.restype = ctypes.c_int
        self.fn.argtypes = [ctypes.c_long, dp, dp, dp, dp, dp, dp, dp, dp, dp]

    def run(self, r: np.ndarray, ts: float, load: np.ndarray | None = None, noise: np.ndarray | None = None, plant: Plant | None = None) -> ArmRun:
        """K samples; ``noise`` (K×J) the sensor's standard normal draws (zeros: none);
        ``plant`` other parameter values of the compiled plant model (an encoder's
        resolution and zero offsets), the loop's own plant by default."""
        plant = self.plant if plant is None else plant
        if plant.model != self.plant.model:
            raise ValueError("run: the plant must be the loop's compiled model (only its parameters may differ)")
        samples = r.shape[0]
        load = np.zeros((samples, self.J)) if load is None else np.ascontiguousarray(load, dtype=float)
        nu = np.zeros((samples, self.J)) if noise is None else np.ascontiguousarray(noise[:samples], dtype=float)
        if nu.shape != (samples, self.J):
            raise ValueError(f"noise must be ({samples}, {self.J}), got {nu.shape}")
        t = np.arange(samples) * ts
        rr = np.ascontiguousarray(r, dtype=float)
        x0 = np.array(plant.x0, dtype=float)
        p = np.array(plant.params, dtype=float)
        x_out, tau_out, y_out = np.zeros((samples, 2 * self.J)), np.zeros((samples, self.J)), np.zeros((samples, self.J))
        ptr = lambda a: a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))  # noqa: E731
        start = time.perf_counter()
        if self.fn(samples, ptr(x0), ptr(t), ptr(rr), ptr(load), ptr(nu), ptr(p), ptr(x_out), ptr(y_out), ptr(tau_out)):
            raise RuntimeError("the CasADi plant step or sensor reported an error")
        return ArmRun(x_out, tau_out, r, time.perf_counter() - start, y_out)


def reference_arm_loop(step: Callable[[np.ndarray, np.ndarray], np.ndarray], plant: Plant, r: np.ndarray, ts: float, load: np.ndarray | None = None) -> ArmRun:
    """The same loop in Python around ``step(y, r) -> τ`` (the reference's)."""
    samples, big_j = r.shape[0], r.shape[1]
    load = np.zeros((samples, big_j)) if load is None else load
    f = plant_functions(plant.model)[0]
    p = np.array(plant.params, dtype=float)
    x = np.array(plant.x0, dtype=float)
    xs, taus = np.zeros((samples, 2 * big_j)), np.zeros((samples, big_j))
    start = time.perf_counter()
    for k in range(samples):
        xs[k] = x
        tau = step(x[0::2].copy(), r[k])
        taus[k] = tau
        x = np.asarray(f(x, tau, k * ts, load[k], p)).ravel()
    return ArmRun(xs, taus, r, time.perf_counter() - start, xs[:, 0::2].copy())
