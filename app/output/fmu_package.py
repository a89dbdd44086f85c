"""Pack the FMU target's text into ``NAME.fmu``: compile the binary for this platform, zip.

``rftc.designer.targets.fmu.target`` renders modelDescription.xml and sources/; this module
compiles ``binaries/linux64/NAME.so`` from those sources with the system's C compiler
and writes the zip. The zip is deterministic for deterministic compiler output (fixed
member order, dates and modes); modelDescription.xml is its first member and stored
uncompressed, so the rftc banner sits in the file's first bytes and ``rftc generate``
recognises its own .fmu when it overwrites one.
"""

from __future__ import annotations

import io
import os
import platform
import shlex
import shutil
import subprocess
import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path

from rftc.designer.design import Design
from rftc.designer.errors import CheckFailed
from rftc.designer.joints import JointsDesign
from rftc.designer.targets.fmu.target import LIBRARY_SUFFIX, PLATFORM

#: How the binary is built: C99, optimised, position independent, libm linked in.
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared")
_DATE = (1980, 1, 1, 0, 0, 0)


def _compiler() -> list[str]:
    if os.environ.get("CC"):
        return shlex.split(os.environ["CC"])
    for name in ("cc", "gcc", "clang"):
        found = shutil.which(name)
        if found:
            return [found]
    raise CheckFailed("the FMU needs a C compiler to build its binary (looked for $CC, cc, gcc, clang); install one")


def compile_binary(design: Design | JointsDesign, files: Mapping[str, str | bytes], folder: Path) -> Path:
    """Write ``files`` into ``folder`` and compile the FMU's shared library there."""
    if (platform.system(), platform.machine()) != ("Linux", "x86_64"):
        raise CheckFailed(
            f"the FMU target builds {PLATFORM} binaries only (this is {platform.system()} {platform.machine()}); run `fmpy compile` on the FMU's sources"
        )
    for name, content in files.items():
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
    sources = folder / "sources"
    out = folder / f"{design.name}{LIBRARY_SUFFIX}"
    units = [str(sources / f"{design.name}.c"), str(sources / f"{design.name}_fmi2.c")]
    command = [*_compiler(), *CFLAGS, f"-I{sources}", *units, "-o", str(out), "-lm"]
    proc = subprocess.run(command, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        first = next((ln for ln in proc.stderr.splitlines() if "error" in ln), proc.stderr.strip() or "(no output)")
        raise CheckFailed(f"the FMU's C does not compile: {first}")
    return out


def package_fmu(design: Design | JointsDesign, files: Mapping[str, str | bytes]) -> dict[str, str | bytes]:
    """{``NAME.fmu``: the zip} from the FMU target's rendered files."""
    with tempfile.TemporaryDirectory(prefix="rftc-fmu-") as tmp:
        binary = compile_binary(design, files, Path(tmp)).read_bytes()
    members = {**files, f"binaries/{PLATFORM}/{design.name}{LIBRARY_SUFFIX}": binary}
    order = ["modelDescription.xml", *sorted(name for name in members if name != "modelDescription.xml")]
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for name in order:
            content = members[name]
            info = zipfile.ZipInfo(name, _DATE)
            info.compress_type = zipfile.ZIP_STORED if name == "modelDescription.xml" else zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.endswith(LIBRARY_SUFFIX) else 0o644) << 16
            archive.writestr(info, content if isinstance(content, bytes) else content.encode())
    return {f"{design.name}.fmu": buffer.getvalue()}
