"""C sources for C-in-the-loop: the plant (CasADi's own codegen) and a small driver.

A Python call per sample would cap C-in-the-loop at ~1e5 samples/s, so the loops run
in C: ``rftc_replay`` feeds recorded (y_k, r_k) to the generated ``<name>_step``;
``rftc_closed_loop`` closes the loop around the CasADi-generated plant step and sensor
(with the sensor's delay line), in the same sample order as the reference (DESIGN.md §3);
``rftc_measure`` runs the sensor alone on recorded states. Each is called once per run.

The driver (``templates/harness/driver.c.jinja``; the multi-joint loop's is ``joints_driver.c.jinja``,
the sensor's delay line ``_sensor_line.c.jinja`` shared by both) is test harness, not product code: it may allocate, and it converts between
the plant's double and the controller's ``<name>_real``. Compiled with
``RFTC_LAW_AFTER_OBSERVE`` (a scheme in the current sample order) it records the state
after each step, the estimate the law acted on; otherwise the state before it.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca

from rftc.designer.templating import render
from rftc.verification.harness.files import write_tree
from rftc.verification.plants.model import PlantModel, plant_functions

PLANT_BASENAME = "rftc_plant"
DRIVER_BASENAME = "rftc_driver"


#: run-time settings of a tunable controller: (parameter, value) pairs, ``NAME_set_<parameter>(s, value)``
Setup = tuple[tuple[str, float], ...]


def sensor_line_source(channels: int, delay: int) -> str:
    """C of the sensor's delay line (``rftc_read``) and the merged work sizes (``rftc_work``)
    for a sensor of ``channels`` readings delayed ``delay`` samples (``_sensor_line.c.jinja``)."""
    return render("harness/_sensor_line.c.jinja", channels=channels, delay=delay)


def _setup_lines(prefix: str, setup: Setup) -> list[str]:
    return [f"status |= {prefix}_set_{parameter.replace('.', '_')}(s, ({prefix}_real){value!r});" for parameter, value in setup]


def driver_source(prefix: str, plant: PlantModel | None, setup: Setup = ()) -> str:
    """The driver for the generated controller ``prefix`` (``templates/harness/driver.c.jinja``);
    with the loop when ``plant``; every init followed by the ``setup`` calls."""
    delay = plant.sensor.delay if plant is not None else 0
    return render(
        "harness/driver.c.jinja",
        p=prefix,
        u=prefix.upper(),
        setup=_setup_lines(prefix, setup),
        pnx=plant.nx if plant is not None else 1,
        channels=1,
        delay=delay,
    )


def write_plant_c(model: PlantModel, out_dir: Path) -> Path:
    """Generate ``rftc_plant.c``/``.h`` (plant step and sensor) with CasADi's codegen."""
    step, sensor = plant_functions(model)
    gen = ca.CodeGenerator(f"{PLANT_BASENAME}.c", {"with_header": True})
    gen.add(step)
    gen.add(sensor)
    gen.generate(f"{out_dir}/")
    return out_dir / f"{PLANT_BASENAME}.c"


def write_driver(prefix: str, plant: PlantModel | None, out_dir: Path, setup: Setup = ()) -> list[Path]:
    """Write the driver (and the plant C when ``plant``); return the C files to compile."""
    [driver] = write_tree(out_dir, {f"{DRIVER_BASENAME}.c": driver_source(prefix, plant, setup)})
    return [driver] if plant is None else [driver, write_plant_c(plant, out_dir)]
