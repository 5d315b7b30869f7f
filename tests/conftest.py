"""Test-session set-up shared by every test module."""

import atexit
import os
import shutil
import tempfile

from hypothesis import settings

# JAX's persistent compilation cache: one temporary folder per test session, never the
# user's home. The test process writes what it compiles there, so the worker processes
# that the sweep and command tests start load the kernels the test process compiled
# for the same shapes instead of compiling them again.
if "RECONFIG_CACHE_DIR" not in os.environ:
    os.environ["RECONFIG_CACHE_DIR"] = tempfile.mkdtemp(prefix="reconfig-test-jax-cache-")
    atexit.register(shutil.rmtree, os.environ["RECONFIG_CACHE_DIR"], ignore_errors=True)
# One CPU device unless the caller asks for more, whatever a command run in-process
# (which asks for one per core) does first: tests that need several devices start a
# subprocess with their own XLA_FLAGS.
if "xla_force_host_platform_device_count" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (
        os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=1"
    ).strip()

# CI (CI=true) replays the same examples every run, so a red CI is always reproducible;
# local runs keep exploring new examples.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

# The test process itself uses that cache (as the reconfig commands do).
from reconfig.app.runtime import enable_compilation_cache  # noqa: E402

enable_compilation_cache()

# The longest test files first (each pass's wall time is its longer worker queue; with
# the long end-to-end files last, one worker ran one alone for minutes): their total
# seconds per file, measured with `--durations` on 2 cores (2026-12-24), slow pass then
# main pass. Every other file keeps its collection order after these. pytest-xdist
# keeps this order with `--no-loadscope-reorder` (pyproject's addopts); its default
# order is by the number of tests in a file.
LONGEST_FIRST = (
    "tests/spatial/test_spatial_pipeline.py",  # 344 s
    "tests/sweeps/test_sweep_signals.py",  # 210 s
    "tests/sweeps/test_sweep.py",  # 203 s
    "tests/spatial/test_hand_pipeline.py",  # 193 s
    "tests/viewer/test_browser.py",  # 144 s
    "tests/planar/test_chain_kernel.py",  # 121 s main pass, 96 s slow
    "tests/spatial/test_spatial_devices.py",  # 115 s
    "tests/planar/test_plan_pipeline.py",  # 112 s
    "tests/planar/test_local_planner.py",  # 101 s
    "tests/planar/test_fingertip_turn.py",  # 80 s
    "tests/experiments/test_experiment_baselines.py",  # 59 s
    "tests/spatial/test_chain_distances.py",  # 51 s
    "tests/planar/test_reference_energy.py",  # 47 s
)


def pytest_collection_modifyitems(config, items):
    rank = {path: i for i, path in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::")[0], len(LONGEST_FIRST)))
