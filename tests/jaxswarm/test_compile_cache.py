"""The command line's persistent compilation cache (jaxswarm.compile_cache)."""

import json
import os
import subprocess
import sys

import jax

from jaxswarm import compile_cache, run

# A process without the test session's cache: it turns on the folder it is given (argv[1]),
# compiles one small program and prints its result and how many executables it loaded.
_PROGRAM = """
import json, sys
import jax, jax.numpy as jnp
from jax import monitoring
from jaxswarm import compile_cache
hits = []
monitoring.register_event_listener(
    lambda event, **_: hits.append(event) if event.endswith("/cache_hits") else None
)
state = compile_cache.start(sys.argv[1])
y = jax.jit(lambda x: jnp.sin(x) @ jnp.cos(x).T)(jnp.arange(64.0).reshape(8, 8) / 64)
print(json.dumps({"state": state, "hits": len(hits), "sum": float(y.sum())}))
"""


def _fresh_process(folder):
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    env.pop(compile_cache.ENV, None)
    out = subprocess.run(
        [sys.executable, "-c", _PROGRAM, folder], env=env, check=True, capture_output=True
    )
    return json.loads(out.stdout.decode().splitlines()[-1])


def test_a_second_process_loads_what_the_first_compiled(tmp_path):
    folder = str(tmp_path / "xla")
    first = _fresh_process(folder)
    second = _fresh_process(folder)
    assert first["state"] == {"dir": folder, "files_at_start": 0}
    assert first["hits"] == 0
    assert second["state"]["files_at_start"] > 0
    assert second["hits"] >= 1
    assert second["sum"] == first["sum"]


def test_off_turns_even_jaxs_own_cache_off(monkeypatch):
    settings = []  # recorded, not applied: the session's own cache stays on
    monkeypatch.setattr(jax.config, "update", lambda name, value: settings.append((name, value)))
    assert compile_cache.start(compile_cache.OFF) == {"dir": None, "files_at_start": 0}
    assert settings == [("jax_enable_compilation_cache", False)]


def test_the_flag_comes_before_the_variable_before_the_default(monkeypatch, tmp_path):
    monkeypatch.delenv(compile_cache.ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    default, source = compile_cache.requested(None)
    assert os.path.dirname(default) == str(tmp_path / "jaxswarm" / "xla") and source is None
    assert default == compile_cache.default_folder()  # one per kind of CPU, the same each time
    monkeypatch.setenv(compile_cache.ENV, "/from/env")
    assert compile_cache.requested(None) == ("/from/env", "$JAXSWARM_COMPILE_CACHE")
    assert compile_cache.requested("/from/flag") == ("/from/flag", "--compile-cache")
    assert compile_cache.requested("off") == (None, "--compile-cache")


def test_an_unwritable_folder_is_a_usage_error(monkeypatch, tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    folder = str(blocker / "xla")
    argv = ["--algo", "dqn", "--out", str(tmp_path / "run"), "--no-progress"]
    assert run.main([*argv, "--compile-cache", folder]) == run.USAGE_ERROR
    err = capsys.readouterr().err
    assert err.startswith(f"error: --compile-cache {folder!r} is not a writable folder")
    monkeypatch.setenv(compile_cache.ENV, folder)
    assert run.main(argv) == run.USAGE_ERROR
    assert f"$JAXSWARM_COMPILE_CACHE {folder!r}" in capsys.readouterr().err
    assert not os.path.exists(tmp_path / "run" / "config.json")


def test_a_cache_jax_was_given_is_kept_when_none_is_named(monkeypatch):
    # The test session's own (tests/conftest.py), as a user's JAX_COMPILATION_CACHE_DIR would be.
    monkeypatch.delenv(compile_cache.ENV, raising=False)
    state = compile_cache.start(None)
    assert state["dir"] == os.environ["JAX_COMPILATION_CACHE_DIR"]
    assert state["files_at_start"] == compile_cache.entries(state["dir"])


def test_a_run_records_its_cache(tiny_run_alone):
    # Whether a run's programs were compiled or loaded changes its train_wall_s.
    with open(os.path.join(tiny_run_alone, "eval.json")) as f:
        recorded = json.load(f)["compile_cache"]
    assert recorded["dir"] == os.environ["JAX_COMPILATION_CACHE_DIR"]
    assert isinstance(recorded["files_at_start"], int)
