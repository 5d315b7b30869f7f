"""Process set-up before JAX starts: one XLA CPU device per core and the persistent
compilation cache. The command line and the sweep's worker processes both call it."""

from __future__ import annotations

import os
from pathlib import Path


def enable_compilation_cache() -> None:
    """Keep compiled kernels between runs (JAX's persistent cache), so a second command
    on a scene of the same shape skips compilation. ``RECONFIG_CACHE_DIR`` names the
    folder (default ``~/.cache/reconfig/jax``); ``RECONFIG_CACHE_DIR=off`` disables it."""
    import jax

    folder = os.environ.get("RECONFIG_CACHE_DIR") or str(Path.home() / ".cache/reconfig/jax")
    if folder.lower() == "off":
        return
    jax.config.update("jax_compilation_cache_dir", folder)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.05)


def use_every_core() -> None:
    """One XLA CPU device per core, so the annealer's chains are split over every core
    (``reconfig.chain_devices``). Takes effect only before JAX starts its
    CPU backend; a device count already in ``XLA_FLAGS`` is kept."""
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" not in flags:
        count = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
        os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={count}"
