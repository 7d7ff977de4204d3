"""SIH: the firmware with the simulated pendulum on the board.

The same SIH firmware (firmware/lib/legswing_sih) runs in the binding
(``legswing twin --target native``) and cross-compiled under QEMU's
Cortex-M7 (``--target qemu``): the same options give the same ticks.csv,
byte for byte, and both verify. Also: the noise generator's own log and
Gaussian, the image's symbols (no ODrive driver, no libm, no soft-float),
a refused setup, and the logger's SIH line.

Under CI=true a missing cross toolchain or QEMU fails; elsewhere the QEMU
tests skip.
"""

from __future__ import annotations

import io
import math
import random
import shutil
import struct
import subprocess

import numpy as np
import pytest

from legswing import _native  # type: ignore[attr-defined]
from legswing.host.device.identity import describe, is_sih
from legswing.host.target.build import TOOL_PREFIX
from legswing.host.target.sih_build import build_sih
from legswing.host.twin.backends import sih_block
from legswing.host.twin.qemu_device import QEMU, QemuSih, QemuSihError
from legswing.host.twin.twin import TwinOptions, build_setup, run_twin
from legswing.host.wire import codec as P
from tests.conftest import IN_CI
from tests.plant_files import write_plant

TOOLS = [TOOL_PREFIX + n for n in ("g++", "ar", "nm")] + [QEMU]


def _require_qemu() -> None:
    missing = [t for t in TOOLS if shutil.which(t) is None]
    if missing:
        if IN_CI:
            pytest.fail(f"missing {', '.join(missing)} (.ci/run installs them)")
        pytest.skip(f"missing {', '.join(missing)}")


def test_det_log_agrees_with_libm_within_an_ulp() -> None:
    rng = random.Random(5)
    xs = [rng.uniform(1e-12, 1.0) for _ in range(20000)] + [0.5, 1.0, 2.0**-106, 0.999999999]
    worst = 0.0
    for x in xs:
        want = math.log(x)
        got = _native.sih_log(x)
        worst = max(worst, abs(got - want) / math.ulp(want) if want != 0.0 else abs(got))
    assert worst <= 1.0, worst


def test_gaussian_has_the_moments_of_a_standard_normal() -> None:
    z = np.array(_native.sih_gaussian(seed=11, pairs=200_000))
    assert abs(z.mean()) < 0.01
    assert abs(z.std() - 1.0) < 0.01
    kurtosis = float(np.mean((z - z.mean()) ** 4) / z.var() ** 2)
    assert abs(kurtosis - 3.0) < 0.05
    a, b = z[0::2], z[1::2]
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.01  # the pair's two deviates are independent
    assert _native.sih_gaussian(seed=11, pairs=10) == _native.sih_gaussian(seed=11, pairs=10)
    assert _native.sih_gaussian(seed=11, pairs=10) != _native.sih_gaussian(seed=12, pairs=10)


def test_a_bad_setup_block_is_refused_natively() -> None:
    block = bytearray(sih_block(build_setup(TwinOptions())))
    with pytest.raises(ValueError, match="magic"):
        _native.SihFirmware(bytes(block[:-1]))
    struct.pack_into("<d", block, 16, -1.0)  # inertia
    with pytest.raises(ValueError, match="not valid"):
        _native.SihFirmware(bytes(block))


def test_the_logger_names_an_sih_image() -> None:
    sih = P.Identity(firmware_version=_native.SIH_FIRMWARE_VERSION, protocol_version=1)
    rig = P.Identity(firmware_version="legswing 0.1.0", protocol_version=1)
    assert is_sih(sih) and not is_sih(rig)
    assert "SIH image" in describe(sih) and "SIH" not in describe(rig)


def test_the_image_has_no_odrive_driver_no_libm_and_no_soft_float() -> None:
    _require_qemu()
    elf = build_sih().elf
    symbols = subprocess.run([TOOL_PREFIX + "nm", "-C", str(elf)], capture_output=True, text=True,
                             check=True).stdout
    names = {line.split()[-1] for line in symbols.splitlines() if line.strip()}
    assert "legswing::sih::det_log(double)" in names  # the listing is demangled
    assert not [n for n in names if "Odrive" in n or "odrive" in n]
    libm = {"sin", "cos", "log", "exp", "sqrt", "pow", "sinf", "logf", "sqrtf"}
    assert not names & libm
    assert not [n for n in names if n.startswith("__aeabi_d") or n.startswith("__aeabi_f")]


def test_the_image_refuses_a_bad_setup() -> None:
    _require_qemu()
    block = bytearray(sih_block(build_setup(TwinOptions())))
    struct.pack_into("<I", block, 96, 0)  # substeps
    with pytest.raises(QemuSihError, match="refused its setup: the setup is not valid"):
        QemuSih(bytes(block))


def test_qemu_twin_is_the_native_twin_byte_for_byte(tmp_path) -> None:
    _require_qemu()
    opts = TwinOptions(swings=3, seed=4, variant="2Mo-2Me-2Ad", target="native")
    native = run_twin(opts, tmp_path / "native")
    said = io.StringIO()
    qemu = run_twin(TwinOptions(**{**opts.__dict__, "target": "qemu"}), tmp_path / "qemu", said)
    # the real logger names the image it recorded
    assert "logger: device: legswing 0.1.0 SIH" in said.getvalue() and "SIH image" in said.getvalue()
    assert native.verify_ok, native.verify_text
    assert qemu.verify_ok, qemu.verify_text
    assert native.swings >= 3 and qemu.swings == native.swings
    a = (native.run / "ticks.csv").read_bytes()
    b = (qemu.run / "ticks.csv").read_bytes()
    rows = a.count(b"\n") - 1
    assert rows > 5000
    assert a == b, "ticks.csv differs between --target native and --target qemu"
    print(f"\nSIH qemu vs native: ticks.csv {len(a)} bytes, {rows} rows, identical")


def test_a_fitted_plant_is_the_same_bytes_on_the_cortex_m7(tmp_path) -> None:
    """Every term of the one plant (det_tanh's Coulomb friction, the offset, a split-tick
    delay, springs) and the rig's drive: native and QEMU give the same ticks.csv."""
    _require_qemu()
    plant = str(write_plant(tmp_path / "plant.json"))
    opts = TwinOptions(swings=2, seed=6, plant=plant, target="native")
    native = run_twin(opts, tmp_path / "native")
    qemu = run_twin(TwinOptions(**{**opts.__dict__, "target": "qemu"}), tmp_path / "qemu")
    assert native.verify_ok and qemu.verify_ok
    assert native.swings == qemu.swings == 2
    a = (native.run / "ticks.csv").read_bytes()
    assert a.count(b"\n") > 2000
    assert a == (qemu.run / "ticks.csv").read_bytes()


@pytest.mark.parametrize("axis", ["pitch", "roll"])
@pytest.mark.parametrize("latency", [0, 3])
def test_the_cpp_imu_model_is_sim_imu_without_noise(axis: str, latency: int) -> None:
    """Hold, latency, Euler wrap/fold and 1/16-degree quantisation: bit for bit
    against sim/imu.py (noise off: the two draw from different generators)."""
    from legswing.sim.imu import ImuConfig, ImuModel

    py = ImuModel(ImuConfig(theta_noise_sd=0.0, omega_noise_sd=0.0, theta_bias=0.01,
                            latency_ticks=latency, euler_axis=axis))
    cpp = _native.SihImuModel(period_ticks=10, latency_ticks=latency, theta_noise_sd=0.0,
                              omega_noise_sd=0.0, theta_bias=0.01, seed=0,
                              euler_axis=("pitch", "roll").index(axis), quantise=True)
    rng = np.random.default_rng(3)
    # wanders past +-pi and +-pi/2, within 3 pi of the bottom (imu_model.cpp's range)
    theta = np.clip(9.0 * np.sin(np.linspace(0.0, 6.0 * np.pi, 5000)) + rng.normal(0.0, 0.05, 5000),
                    -9.0, 9.0)
    omega = rng.normal(0.0, 3.0, 5000)
    assert theta.max() > 3.5 and theta.min() < -3.5
    for k in range(5000):
        a = py.read(k, float(theta[k]), float(omega[k]))
        b = cpp.read(k, float(theta[k]), float(omega[k]))
        assert (struct.pack("<dd?", a.theta, a.omega, a.fresh)
                == struct.pack("<dd?", *b)), (k, a, b)
