"""Builds the rig's test FMUs (FMI 2.0 and 3.0 co-simulation) from the C source in
hil_tests/fmus/ with gcc: no FMU binary is committed. Knobs make the bad FMUs of the
import tests (no co-simulation, wrong platform directory)."""

from __future__ import annotations

import subprocess
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "fmus" / "aea_test_load.c"
MODEL_ID = "aea_test_load"

# name, value reference, causality, type (FMI 2.0 name), start
VARIABLES = [
    ("v_supply", 0, "input", "Real", 0.0),
    ("mode", 1, "input", "Real", 0.0),
    ("p_elec", 2, "output", "Real", None),
    ("p_nominal_w", 3, "parameter", "Real", 1500.0),
    ("v_nominal_v", 4, "parameter", "Real", 270.0),
    ("tau_s", 5, "parameter", "Real", 0.0),
    ("mode_step", 6, "parameter", "Real", 0.15),
    ("fail_at_s", 7, "parameter", "Real", -1.0),
    ("steps", 8, "output", "Integer", None),
]


def _md2(cosim: bool) -> str:
    iface = (
        f'<CoSimulation modelIdentifier="{MODEL_ID}" canHandleVariableCommunicationStepSize="true"/>'
        if cosim
        else f'<ModelExchange modelIdentifier="{MODEL_ID}"/>'
    )
    rows = []
    for name, vr, caus, ty, start in VARIABLES:
        var = ' variability="fixed"' if caus == "parameter" else ""
        init = ' initial="calculated"' if caus == "output" else ""
        st = f' start="{start}"' if start is not None else ""
        t = f"<{ty}{st}/>" if ty != "Integer" or st else f"<{ty}/>"
        rows.append(
            f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="{caus}"{var}{init}>{t}</ScalarVariable>'
        )
    outs = [i + 1 for i, v in enumerate(VARIABLES) if v[2] == "output"]
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<fmiModelDescription fmiVersion="2.0" modelName="{MODEL_ID}" guid="{{aea-test-load-2}}" '
        'generationTool="aea-hil hil_tests/fmu_build.py" variableNamingConvention="flat">\n'
        f"  {iface}\n  <ModelVariables>\n" + "\n".join(rows) + "\n  </ModelVariables>\n"
        "  <ModelStructure><Outputs>"
        + "".join(f'<Unknown index="{i}"/>' for i in outs)
        + "</Outputs></ModelStructure>\n</fmiModelDescription>\n"
    )


def _md3(cosim: bool) -> str:
    iface = (
        f'<CoSimulation modelIdentifier="{MODEL_ID}" canHandleVariableCommunicationStepSize="true"/>'
        if cosim
        else f'<ModelExchange modelIdentifier="{MODEL_ID}"/>'
    )
    rows = []
    for name, vr, caus, ty, start in VARIABLES:
        t3 = {"Real": "Float64", "Integer": "Int32"}[ty]
        var = ' variability="fixed"' if caus == "parameter" else ""
        st = f' start="{start}"' if start is not None else ""
        rows.append(f'    <{t3} name="{name}" valueReference="{vr}" causality="{caus}"{var}{st}/>')
    outs = [v[1] for v in VARIABLES if v[2] == "output"]
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<fmiModelDescription fmiVersion="3.0" modelName="{MODEL_ID}" '
        'instantiationToken="{aea-test-load-3}" generationTool="aea-hil hil_tests/fmu_build.py">\n'
        f"  {iface}\n  <ModelVariables>\n" + "\n".join(rows) + "\n  </ModelVariables>\n"
        "  <ModelStructure>"
        + "".join(f'<Output valueReference="{vr}"/>' for vr in outs)
        + "</ModelStructure>\n</fmiModelDescription>\n"
    )


def build_fmu(
    out_dir: Path,
    fmi: int,
    *,
    name: str | None = None,
    cosim: bool = True,
    platform_dir: str | None = None,
) -> Path:
    """Compiles the test FMU for FMI `fmi` (2 or 3) into `out_dir/NAME.fmu`."""
    out_dir.mkdir(parents=True, exist_ok=True)
    name = name or f"test_load_fmi{fmi}"
    so = out_dir / f"{name}.so"
    subprocess.run(
        ["gcc", "-shared", "-fPIC", "-O2", f"-DAEA_FMI={fmi}", "-o", str(so), str(SOURCE), "-lm"],
        check=True,
    )
    plat = platform_dir or ("linux64" if fmi == 2 else "x86_64-linux")
    fmu = out_dir / f"{name}.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", _md2(cosim) if fmi == 2 else _md3(cosim))
        z.write(so, f"binaries/{plat}/{MODEL_ID}.so")
        z.writestr("resources/README.txt", "aea-hil test FMU\n")
    so.unlink()
    return fmu
