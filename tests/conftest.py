"""Test-session set-up shared by every test module."""

import os

from hypothesis import settings

# Tests must not write JAX's persistent compilation cache into the user's home.
os.environ.setdefault("RECONFIG_CACHE_DIR", "off")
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
