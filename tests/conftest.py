"""Test-session setup: one JAX compilation cache, and quick compiles, for the session, its
pytest-xdist workers and the processes they start.

Several tests compile the same programs (the CLI's tiny runs, in this process and in
subprocesses); the cache turns the repeats into loads. It lives in a fresh folder per session,
so nothing carries over between runs.

Compiling, not running, is most of the default tier's time: its programs are small and run for a
few ticks. So the default tier asks XLA for its quickest backend compile (LLVM at -O0). For the
device tests' tiny run that cuts the compile of its three main programs from 36 s to 23 s, and
its 20-tick chunk runs in 0.17 s instead of 0.13 (`python -m benchmarks.compile_time`,
benchmarks/README.md). The numbers it computes differ from an optimised build's in their last
bits, which no test depends on: every bit-identity the tests check (resume, seeds alone and
batched, devices, processes) compares two programs compiled alike. The slow tier (`-m slow`:
learning runs, where running dominates) and any XLA_FLAGS that already choose a level keep XLA's
default.
"""

import os
import shutil
import tempfile

import jax

# The controller makes the folder; its xdist workers, started later, inherit it.
_OWNER = "JAXSWARM_TEST_CACHE" not in os.environ
if _OWNER:
    os.environ["JAXSWARM_TEST_CACHE"] = tempfile.mkdtemp(prefix="jaxswarm-test-cache-")
_CACHE = os.environ["JAXSWARM_TEST_CACHE"]
# Inherited by subprocesses. Every program is cached, however quick: a CLI run in a subprocess
# compiles about 150 small ones (a tenth of a second each at -O0) besides its few large ones.
os.environ["JAX_COMPILATION_CACHE_DIR"] = _CACHE
os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"
jax.config.update("jax_compilation_cache_dir", _CACHE)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)

QUICK_COMPILE = "--xla_backend_optimization_level=0"


def pytest_configure(config):
    # Before any test starts JAX's backend, which reads XLA_FLAGS once.
    flags = os.environ.get("XLA_FLAGS", "")
    if "slow" in (config.option.markexpr or "").replace("not slow", ""):
        return
    if "xla_backend_optimization_level" not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} {QUICK_COMPILE}".strip()


def pytest_sessionfinish(session, exitstatus):
    if _OWNER:
        shutil.rmtree(_CACHE, ignore_errors=True)
