"""Test-session setup: one JAX compilation cache for the session and the processes it starts.

Several tests compile the same programs (the CLI's tiny runs, in this process and in
subprocesses); the cache turns the repeats into loads. It lives in a fresh folder per session,
so nothing carries over between runs.
"""

import os
import tempfile

import jax

_CACHE = tempfile.mkdtemp(prefix="jaxswarm-test-cache-")
os.environ["JAX_COMPILATION_CACHE_DIR"] = _CACHE  # inherited by subprocesses
jax.config.update("jax_compilation_cache_dir", _CACHE)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


def pytest_sessionfinish(session, exitstatus):
    import shutil

    shutil.rmtree(_CACHE, ignore_errors=True)
