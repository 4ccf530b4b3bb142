"""Process-wide runtime set-up: XLA flags, thread counts and the JAX compilation cache.

This is the one module that changes lasting process state, and only when
:func:`configure` is called. Importing momentmatch or fitting an estimator
changes nothing of the kind: a library user who never calls it keeps JAX's and
the BLAS's defaults. The command line, the study's Dask workers and the scripts
in ``bench/`` call it. docs/design.md ("Runtime set-up") explains each setting.
"""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Optional, Union

from ._checks import positive_int
from .errors import ValidationError
from .extras import installed

#: XLA CPU flags for one computation per core: the trainer runs one compiled call per
#: core itself, and XLA's intra-op threads only slow these small products down.
SINGLE_THREAD_XLA_FLAGS = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"

#: Environment variables read by :func:`configure` (and by :func:`trainer_threads`).
THREADS_VARIABLE = "MOMENTMATCH_THREADS"
CACHE_VARIABLE = "MOMENTMATCH_CACHE_DIR"
#: JAX's own variables for its persistent cache: the folder, and the compile time below which a
#: program is not cached (each trainer compiles in about a second, below JAX's default threshold).
_JAX_CACHE_VARIABLE = "JAX_COMPILATION_CACHE_DIR"
_JAX_MIN_COMPILE_VARIABLE = "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"


def default_cache_dir() -> Path:
    """``~/.cache/momentmatch/jax``: where the on-disk cache of compiled trainers lives by default.

    Examples
    --------
    >>> import momentmatch as mm
    >>> mm.runtime.default_cache_dir().parts[-3:]
    ('.cache', 'momentmatch', 'jax')
    """
    return Path.home() / ".cache" / "momentmatch" / "jax"


@dataclass(frozen=True)
class RuntimeSettings:
    """What :func:`configure` applied.

    Examples
    --------
    >>> import momentmatch as mm
    >>> applied = mm.runtime.configure(threads=1, jax_cache=False)
    >>> applied.threads, applied.jax_cache, applied.blas_threads
    (1, None, None)
    """

    threads: int
    jax_cache: Optional[str]
    xla_flags: str
    blas_threads: Optional[int]


_settings: Optional[RuntimeSettings] = None


def _env_threads() -> Optional[int]:
    text = os.environ.get(THREADS_VARIABLE, "").strip()
    if not text:
        return None
    try:
        return positive_int(THREADS_VARIABLE, int(text))
    except ValueError as exc:
        raise ValidationError(THREADS_VARIABLE, f"expected a positive integer, got {text!r}") from exc


def _cache_folder(jax_cache: Union[str, os.PathLike, bool, None]) -> Optional[str]:
    if jax_cache is None:
        if CACHE_VARIABLE in os.environ:
            return os.environ[CACHE_VARIABLE] or None  # empty: no cache
        return str(default_cache_dir())
    if jax_cache is True:
        return str(default_cache_dir())
    if jax_cache is False:
        return None
    if isinstance(jax_cache, (str, os.PathLike)):
        return os.fspath(jax_cache) or None
    raise ValidationError("jax_cache", f"expected a folder, True, False or None, got {jax_cache!r}")


def configure(threads: Optional[int] = None, jax_cache: Union[str, os.PathLike, bool, None] = None,
              blas_threads: Optional[int] = None) -> RuntimeSettings:
    """Opt in to the runtime settings that the command line and the study workers use.

    Call it before the first JAX computation: XLA reads its flags when its CPU
    backend starts. It does not import JAX: where JAX is not imported yet, the
    cache is set in JAX's own environment variables (``JAX_COMPILATION_CACHE_DIR``
    and ``JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS``), which JAX reads when it
    is imported, here or in a process started from here.

    Parameters
    ----------
    threads : int, optional
        Concurrent trainings of the neural trainer in this process (one compiled
        call per core). Default: ``MOMENTMATCH_THREADS``, else the number of cores.
    jax_cache : str, path, bool or None
        Folder of JAX's persistent compilation cache. ``None`` (default):
        ``MOMENTMATCH_CACHE_DIR`` if set (empty turns the cache off), else
        ``~/.cache/momentmatch/jax``; ``True``: that default; ``False``: no cache.
    blas_threads : int, optional
        Limit the BLAS and OpenMP thread pools to this many threads
        (threadpoolctl); default: leave them alone.

    Returns
    -------
    RuntimeSettings

    Examples
    --------
    >>> import momentmatch as mm
    >>> applied = mm.runtime.configure(threads=2, jax_cache=False)
    >>> applied.threads, "--xla_cpu_multi_thread_eigen=false" in applied.xla_flags
    (2, True)
    >>> mm.runtime.configure(threads=0)
    Traceback (most recent call last):
        ...
    momentmatch.errors.ValidationError: threads: ...
    """
    global _settings
    threads = positive_int("threads", threads) if threads is not None else (_env_threads() or os.cpu_count() or 1)
    folder = _cache_folder(jax_cache)
    if blas_threads is not None:
        from threadpoolctl import threadpool_limits

        threadpool_limits(positive_int("blas_threads", blas_threads))
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_cpu_multi_thread_eigen" not in flags:  # a user's own choice wins
        flags = f"{flags} {SINGLE_THREAD_XLA_FLAGS}".strip()
        os.environ["XLA_FLAGS"] = flags
    jax = sys.modules.get("jax")
    if jax is not None or installed("jax"):  # without JAX, nothing to set
        # A cache the user set for JAX is kept: in JAX, or in its variable for a JAX not imported yet.
        users = jax.config.jax_compilation_cache_dir if jax is not None else os.environ.get(_JAX_CACHE_VARIABLE)
        if jax_cache is None and CACHE_VARIABLE not in os.environ and users:
            folder = users
        if jax is not None:
            jax.config.update("jax_compilation_cache_dir", folder)
            if folder is not None:
                jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        elif folder is None:
            os.environ.pop(_JAX_CACHE_VARIABLE, None)
        else:
            # JAX reads these when it is imported. Importing it here would cost every study worker and
            # command the import of JAX, which only the neural methods use.
            os.environ[_JAX_CACHE_VARIABLE] = folder
            os.environ[_JAX_MIN_COMPILE_VARIABLE] = "0"
    _settings = RuntimeSettings(threads, folder, flags, blas_threads)
    return _settings


@contextmanager
def worker_limits(blas_threads: int = 1) -> Iterator[RuntimeSettings]:
    """Run a block under a study worker's limits: one trainer thread, ``blas_threads`` BLAS threads.

    The thread counts change the order of BLAS's sums, and so the last bits of a
    result: a task run in this process (``--workers 1``, or a Fig. 5 run computed
    again) must compute what a worker computes. Scoped: the caller's thread pools
    and :func:`trainer_threads` come back on exit, also on an exception. XLA's
    flags cannot change once JAX has started; :func:`configure` sets the same ones
    as a worker's, and ``run_study`` calls it.

    Examples
    --------
    >>> import momentmatch as mm
    >>> _ = mm.runtime.configure(threads=2, jax_cache=False)
    >>> with mm.runtime.worker_limits():
    ...     mm.runtime.trainer_threads()
    1
    >>> mm.runtime.trainer_threads()
    2
    """
    from threadpoolctl import threadpool_limits

    global _settings
    saved = _settings
    flags = os.environ.get("XLA_FLAGS", "")
    _settings = RuntimeSettings(1, saved.jax_cache if saved else None, saved.xla_flags if saved else flags,
                                positive_int("blas_threads", blas_threads))
    try:
        with threadpool_limits(limits=blas_threads):
            yield _settings
    finally:
        _settings = saved


def settings() -> Optional[RuntimeSettings]:
    """What :func:`configure` last applied in this process, or None.

    Examples
    --------
    >>> import momentmatch as mm
    >>> applied = mm.runtime.configure(threads=1, jax_cache=False)
    >>> mm.runtime.settings() == applied
    True
    """
    return _settings


def trainer_threads() -> int:
    """Concurrent trainings on a CPU: :func:`configure`'s value, else ``MOMENTMATCH_THREADS``, else the cores.

    Examples
    --------
    >>> import momentmatch as mm
    >>> _ = mm.runtime.configure(threads=2, jax_cache=False)
    >>> mm.runtime.trainer_threads()
    2
    """
    if _settings is not None:
        return _settings.threads
    return _env_threads() or os.cpu_count() or 1


def worker_environment() -> dict[str, str]:
    """Environment for study worker processes: one BLAS, OpenMP, XLA and trainer thread each.

    One process per core is faster than threads fighting over the cores.

    Examples
    --------
    >>> import momentmatch as mm
    >>> env = mm.runtime.worker_environment()
    >>> env["OMP_NUM_THREADS"], env["MOMENTMATCH_THREADS"]
    ('1', '1')
    """
    return {
        "OMP_NUM_THREADS": "1",
        "OPENBLAS_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        THREADS_VARIABLE: "1",
        "XLA_FLAGS": SINGLE_THREAD_XLA_FLAGS,
    }
