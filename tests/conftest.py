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
