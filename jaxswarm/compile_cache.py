"""The command line's persistent compilation cache: a later run of the same program loads XLA's
executables from disk instead of compiling them again.

Compiling is a fifth of the default run: on the 2-core machine it took 223 s end to end with an
empty cache and 183 s again with the cache the first run filled (README.md, "What the default
run does").
The cache keys each executable on the program, the XLA flags and the versions, and a loaded
executable is the one that was compiled, so a run computes the same numbers with the cache or
without it. XLA checks on loading that an executable suits the CPU and compiles it again if not
(on some Intel CPUs it never does, jax-ml/jax#38445, and the cache only costs disk there).
Only the command line turns it on: importing jaxswarm as a library changes no JAX setting.
"""

import hashlib
import importlib.util
import json
import os

from jaxswarm import files

ENV = "JAXSWARM_COMPILE_CACHE"
OFF = "off"
# JAX evicts the least recently used executables past this; the default run's 436 files are 3 MB.
MAX_BYTES = 2 * 1024**3


def cache_root() -> str:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "jaxswarm", "xla")


def default_folder() -> str:
    """cache_root()/<a name for this kind of CPU>: a home folder shared by machines of several
    kinds keeps each kind's executables apart, rather than each replacing the other's."""
    from jaxswarm.devices import host_cpu  # imports JAX, which `--help` does not need

    kind = json.dumps(host_cpu(), sort_keys=True).encode()
    return os.path.join(cache_root(), "cpu-" + hashlib.sha256(kind).hexdigest()[:12])


def requested(flag: str | None) -> tuple[str | None, str | None]:
    """-> (the folder, None for no cache; where the user named it, None for the default):
    --compile-cache, else $JAXSWARM_COMPILE_CACHE, else the default folder."""
    for source, given in (("--compile-cache", flag), (f"${ENV}", os.environ.get(ENV))):
        if given:
            return (None if given == OFF else given), source
    return default_folder(), None


def entries(folder: str | None) -> int:
    """How many files the cache folder holds (0 for none): a run that starts with the
    executables it needs already there compiles little."""
    if not folder or not os.path.isdir(folder):
        return 0
    return sum(1 for name in os.listdir(folder) if not name.startswith("."))


def enable(folder: str | None, source: str | None = "--compile-cache") -> str | None:
    """Turns JAX's persistent compilation cache on in `folder`, or off for None. -> the folder
    in use, or None.

    `source` says where the user named the folder (--compile-cache, $JAXSWARM_COMPILE_CACHE);
    what they name is used, even over JAX's own setting. A named folder that cannot be written
    raises ValueError. With nothing named (`source` None), a cache JAX has already been given
    (JAX_COMPILATION_CACHE_DIR: the user's own, or a test session's) is kept, and a default
    folder that cannot be written is skipped with a note, since no cache only costs time.
    Called before the process compiles anything: JAX reads the folder at its first compile.
    """
    import jax

    if source is None and jax.config.jax_compilation_cache_dir:
        return jax.config.jax_compilation_cache_dir
    if folder is None:
        jax.config.update("jax_enable_compilation_cache", False)
        return None
    why = files.why_not_writable(folder)
    if why is not None:
        if source is not None:
            raise ValueError(
                f"{source} {folder!r} is not a writable folder ({why}); give another "
                f"folder, or '{OFF}' for none"
            )
        print(f"note: no compilation cache: {folder} is not writable ({why})", flush=True)
        return None
    jax.config.update("jax_compilation_cache_dir", folder)
    # JAX's eviction locks the folder with `filelock` (a dependency); without it a size limit
    # would turn the cache off, so the folder would grow instead.
    if importlib.util.find_spec("filelock") is not None:
        jax.config.update("jax_compilation_cache_max_size", MAX_BYTES)
    # Every program, however quick: besides its few large ones a run compiles about 150 small
    # ones (eager operations, a tenth of a second or more each), which load in milliseconds.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    return folder


def add_argument(parser) -> None:
    """The --compile-cache flag of a command line (see `start`)."""
    parser.add_argument(
        "--compile-cache",
        default=None,
        metavar="FOLDER",
        help=f"where compiled programs are kept for later runs (${ENV}, else "
        f"{cache_root()}/cpu-<this kind of CPU>; '{OFF}': none)",
    )


def start(flag: str | None) -> dict:
    """The cache a command asked for (its --compile-cache value), turned on before anything
    compiles -> {"dir", "files_at_start"} for its records. ValueError for a named folder that
    cannot be written."""
    folder = enable(*requested(flag))
    return {"dir": folder, "files_at_start": entries(folder)}
