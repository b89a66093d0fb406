"""`backend="gpu"`: the same driver loop with the GPU backend (wgpu; Mesa's lavapipe where there is no
GPU): the same physics as the CPU's to float precision, and views of the host copy that a sync makes
current. Skipped, saying why, where no Vulkan adapter exists."""

import json
import subprocess

import numpy as np
import pytest

import tactus
from conftest import read_vtu

# A few hundred particles: water on a floor, a jelly cube on the water, a rigid cube beside it.
SCENE = """[world]
spacing = 0.02
dt = 2e-4
domain = { min = [-0.5, -0.5, -0.5], max = [0.5, 0.5, 0.5] }
solver = { speed_of_sound = 10.0 }

[[body]]
name = "floor"
state = "static"
shape = { type = "box", size = [0.2, 0.04, 0.2] }
position = [0.0, -0.02, 0.0]
material = { density = 1000.0 }

[[body]]
name = "water"
state = "fluid"
shape = { type = "box", size = [0.1, 0.06, 0.1] }
position = [0.0, 0.03, 0.0]
material = { density = 1000.0, viscosity = 0.2 }

[[body]]
name = "jelly"
state = "deformable"
shape = { type = "box", size = [0.06, 0.06, 0.06] }
position = [0.0, 0.1, 0.0]
material = { density = 1100.0, viscosity = 0.5, young_modulus = 2.0e4, poisson_ratio = 0.3 }

[[body]]
name = "cube"
state = "rigid"
shape = { type = "box", size = [0.04, 0.04, 0.04] }
position = [0.07, 0.12, 0.0]
material = { density = 500.0 }
"""

STEPS = 20


def build(backend):
    return tactus.Scene.from_toml(SCENE).build(backend=backend)


def gpu_world():
    try:
        return build("gpu")
    except RuntimeError as e:
        if "no GPU adapter" in str(e):
            pytest.skip(f"no Vulkan adapter for the GPU backend here: {e}")
        raise


def by_id(world, a):
    return a[np.argsort(world.particle_ids)]


def test_the_gpu_backend_steps_as_the_cpu_does():
    gpu = gpu_world()
    cpu = build("cpu")
    assert (cpu.backend, gpu.backend) == ("cpu", "gpu")
    assert gpu.device_name.startswith("gpu: ")
    assert 200 <= gpu.particle_count <= 500
    x0 = by_id(cpu, cpu.positions).copy()
    np.testing.assert_allclose(by_id(gpu, gpu.positions), x0, rtol=0, atol=1e-6)
    # The driver holds the applied wrench for both backends.
    for w in (cpu, gpu):
        w.body("cube").apply_wrench((0.05, 0.0, 0.0))
        w.step(STEPS)
    assert (gpu.steps, gpu.time) == (cpu.steps, cpu.time) == (STEPS, cpu.time)
    c = by_id(cpu, cpu.positions).astype(np.float64)
    g = by_id(gpu, gpu.positions).astype(np.float64)
    scale = np.abs(c).max()
    assert np.abs(g - c).max() <= 1e-4 * scale, f"positions differ by {np.abs(g - c).max():.3e} m"
    # Both moved, and by the same amounts (the comparison above alone would pass unstepped).
    dc, dg = c - x0, g - x0
    assert np.abs(dc).max() > 1e-6
    assert np.abs(dg - dc).max() <= 1e-3 * np.abs(dc).max(), f"displacements differ by {np.abs(dg - dc).max():.3e} of {np.abs(dc).max():.3e} m"
    pc, pg = by_id(cpu, cpu.pressures), by_id(gpu, gpu.pressures)
    assert pc.max() > 10.0, "the water presses on the floor"
    assert np.abs(pg - pc).max() <= 1e-3 * pc.max(), f"pressures differ by {np.abs(pg - pc).max():.3e} Pa"
    vc = cpu.body("cube").velocity
    vg = gpu.body("cube").velocity
    assert vc[0] > 0.0, "the applied wrench pushed the cube along x"
    np.testing.assert_allclose(vg, vc, rtol=1e-3, atol=1e-6)
    np.testing.assert_allclose(gpu.body("jelly").position, cpu.body("jelly").position, rtol=1e-4)


def test_gpu_views_are_the_host_copy_and_a_sync_makes_them_current():
    gpu = gpu_world()
    view = gpu.positions
    assert not view.flags.owndata and not view.flags.writeable
    assert view.ctypes.data == gpu.buffer_address("positions")
    before = view.copy()
    gpu.step(STEPS)
    gpu.sync()
    # The held view is the synced host copy: the state after the steps, the same as a new view.
    assert view.ctypes.data == gpu.buffer_address("positions")
    np.testing.assert_array_equal(view, gpu.positions)
    assert not np.array_equal(view, before)
    assert np.isfinite(view).all()


def test_run_on_the_gpu_writes_what_the_cli_writes_with_backend_gpu(tmp_path, tactus_bin):
    # `tactus.run(backend="gpu")` is `tactus --backend gpu run`: the same bytes, and not the CPU's run,
    # which it follows to float precision. Byte equality holds by design on any GPU, not only on
    # lavapipe, as long as both runs use the same adapter and driver (docs/gpu.md, "What is
    # deterministic"): every sum is a gather in a fixed order or a fixed tree, the only atomics are
    # integer ones whose result does not depend on the order (counts, min/max, cursors whose scatter is
    # then sorted by index), and nothing depends on timing (no device here, so no pipelining). Both runs
    # take the first adapter wgpu offers in the same environment; summary.json says which, so that a
    # machine where they would differ fails on that, not on the bytes.
    path = tmp_path / "s.toml"
    path.write_text(SCENE + '\n[output]\nframe_interval = 0.004\nprobes = ["cube", "jelly"]\n')
    duration = STEPS * 2e-4
    try:
        report = tactus.run(tactus.Scene.from_file(path), out=tmp_path / "gpu", duration=duration, backend="gpu")
    except RuntimeError as e:
        if "no GPU adapter" in str(e):
            pytest.skip(f"no Vulkan adapter for the GPU backend here: {e}")
        raise
    assert (report["steps"], report["frames"]) == (STEPS, 2)
    cli = tmp_path / "cli"
    subprocess.run([tactus_bin, "--backend", "gpu", "run", str(path), "--out", str(cli), "--quiet", "--duration", str(duration)], check=True, capture_output=True)
    backend = [json.loads((d / "summary.json").read_text())["backend"] for d in (tmp_path / "gpu", cli)]
    assert backend[0]["kind"] == "gpu" and backend[0]["adapter"], backend
    assert backend[0] == backend[1], f"the two runs used different adapters: {backend}"
    assert (tmp_path / "gpu" / "forces.csv").read_bytes() == (cli / "forces.csv").read_bytes()
    last = "frames/frame_00001.vtu"
    assert (tmp_path / "gpu" / last).read_bytes() == (cli / last).read_bytes()
    tactus.run(tactus.Scene.from_file(path), out=tmp_path / "cpu", duration=duration)
    g, c = read_vtu(tmp_path / "gpu" / last), read_vtu(tmp_path / "cpu" / last)
    x0 = read_vtu(tmp_path / "cpu" / "frames/frame_00000.vtu")
    g, c, x0 = (f["Points"][np.argsort(f["particle_id"])].astype(np.float64) for f in (g, c, x0))
    assert g.tobytes() != c.tobytes(), "the GPU's run is bit for bit the CPU's: did the GPU run?"
    dc = np.abs(c - x0).max()
    assert dc > 1e-6
    assert np.abs(g - c).max() <= 1e-3 * dc, f"positions differ by {np.abs(g - c).max():.3e} m of {dc:.3e} m moved"


def test_an_unknown_backend_is_refused():
    with pytest.raises(ValueError, match='"cpu" or "gpu"'):
        build("tpu")
