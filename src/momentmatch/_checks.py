"""Input checks shared by the modules: each failure names the field and what was expected."""

from __future__ import annotations

import os
from typing import Any, Callable

import numpy as np

from .errors import ValidationError


def as_float_array(name: str, value: Any, ndim: int | tuple[int, ...]) -> np.ndarray:
    """Return ``value`` as a finite float64 array with ``ndim`` dimensions.

    Strings, bytes and booleans are refused although numpy converts them
    (``"1e-3"`` to 0.001, True to 1.0): a number where a number goes, everywhere
    the same way (:func:`is_real_number`).

    Raises
    ------
    ValidationError
        If it cannot be converted, holds strings, bytes or booleans, has the wrong
        number of dimensions, or holds NaN or infinite entries.
    """
    if np.iscomplexobj(value):
        raise ValidationError(name, "expected real numbers, got complex values")
    found = _not_numbers(value)
    if found is not None:
        kind, example = found
        what = repr(value) if example is value else f"{kind} (such as {example!r})"
        raise ValidationError(name, f"expected an array of numbers, got {what}")
    try:
        arr = np.array(value, dtype=float)  # a copy: callers may freeze it
    except (TypeError, ValueError) as exc:
        raise ValidationError(name, f"expected an array of numbers, got {_describe(value)}") from exc
    allowed = (ndim,) if isinstance(ndim, int) else ndim
    if arr.ndim not in allowed:
        want = " or ".join(f"{d}-D" for d in allowed)
        raise ValidationError(name, f"expected a {want} array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
        raise ValidationError(name, f"expected finite values, found {bad} NaN or infinite entries")
    return arr


#: numpy dtype kinds that ``np.array(..., dtype=float)`` converts but that are not numbers.
_NOT_NUMBER_KINDS = {"U": "strings", "S": "bytes", "b": "booleans"}


def _not_numbers(value: Any) -> tuple[str, Any] | None:
    """``(kind, example)`` when ``value`` (an array, or nested lists and tuples) holds strings, bytes or booleans."""
    if isinstance(value, str):
        return "strings", value
    if isinstance(value, bytes):
        return "bytes", value
    if isinstance(value, (bool, np.bool_)):
        return "booleans", value
    if isinstance(value, np.ndarray):
        if value.dtype.kind in _NOT_NUMBER_KINDS:
            return _NOT_NUMBER_KINDS[value.dtype.kind], value.flat[0].item() if value.size else value
        if value.dtype.kind != "O":
            return None
        items = value.flat
    elif isinstance(value, (list, tuple)):
        items = value
    else:
        return None
    return next(filter(None, map(_not_numbers, items)), None)


def is_real_number(value: Any) -> bool:
    """Whether ``value`` is a real number: an int or float (numpy's too), not a bool and not a string."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def number_pair(name: str, value: Any, what: str) -> tuple[float, float]:
    """``value`` as two floats, raising unless it is a pair of real numbers (``what`` names them: ``"(t0, t1)"``)."""
    try:
        first, second = value
    except (TypeError, ValueError):
        first = second = None
    if not (is_real_number(first) and is_real_number(second)):
        raise ValidationError(name, f"expected two numbers {what}, got {value!r}")
    return float(first), float(second)


def _describe(value: Any) -> str:
    """A short description of a bad value: strings and numbers as they are, other objects by type."""
    if isinstance(value, (str, bytes, int, float)) or value is None:
        return repr(value)
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return repr(value.item())
    return type(value).__name__


def strictly_increasing(name: str, t: np.ndarray) -> None:
    """Raise unless the 1-D array ``t`` is strictly increasing."""
    if t.size > 1:
        steps = np.diff(t)
        if np.any(steps <= 0):
            i = int(np.argmax(steps <= 0))
            raise ValidationError(
                name, f"expected strictly increasing times, but {name}[{i + 1}]={float(t[i + 1])!r} "
                f"does not exceed {name}[{i}]={float(t[i])!r}"
            )


def positive_int(name: str, value: Any, minimum: int = 1) -> int:
    """Return ``value`` as an int, raising unless it is an integer >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValidationError(name, f"expected an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise ValidationError(name, f"expected an integer >= {minimum}, got {value}")
    return int(value)


def positive_float(name: str, value: Any, allow_inf: bool = False) -> float:
    """Return ``value`` as a float, raising unless it is a real number > 0 (finite unless ``allow_inf``)."""
    if not is_real_number(value) or not value > 0 or (not allow_inf and not np.isfinite(value)):
        raise ValidationError(name, f"expected a positive {'' if allow_inf else 'finite '}number, got {value!r}")
    return float(value)


def nonnegative_float(name: str, value: Any) -> float:
    """Return ``value`` as a float, raising unless it is a real number (not a string or bool), finite and >= 0."""
    if not is_real_number(value):
        raise ValidationError(name, f"expected a non-negative number, got {value!r}")
    out = float(value)
    if not np.isfinite(out) or out < 0:
        raise ValidationError(name, f"expected a finite number >= 0, got {value!r}")
    return out


def available_memory() -> int | None:
    """Bytes of memory available now (``psutil.virtual_memory().available``), or None where it cannot be told.

    psutil comes with Dask's ``distributed``; without it, Linux's free pages
    (``os.sysconf``) stand in, a lower figure since they leave out the page cache.
    """
    try:
        import psutil
    except ImportError:
        try:
            return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (AttributeError, ValueError, OSError):
            return None
    return int(psutil.virtual_memory().available)


def check_memory(name: str, n: int, needed: Callable[[int], int], what: str) -> None:
    """Raise before anything is allocated unless ``needed(n)`` bytes fit in the memory available.

    Parameters
    ----------
    name : str
        The field the size comes from (``"n_samples"``, ``"dataset"``).
    n : int
        The number N of samples asked for.
    needed : callable
        Bytes that N samples need on the path the computation takes; increasing in N.
    what : str
        What needs them, as the message's subject: ``"the trajectory of w, x and y"``.

    Raises
    ------
    ValidationError
        On ``name``: the GiB that N needs, the GiB available, and the largest N that
        fits, so that a user can ask for what the machine can do instead of meeting
        numpy's MemoryError in the middle of the work.
    """
    available = available_memory()
    if available is None or needed(n) <= available:
        return
    fits, too_many = 0, n  # the largest N that fits lies in [fits, too_many)
    while too_many - fits > 1:
        middle = (fits + too_many) // 2
        fits, too_many = (middle, too_many) if needed(middle) <= available else (fits, middle)
    raise ValidationError(
        name, f"{what} at N = {n} samples needs {needed(n) / 2**30:.3g} GiB, more than the "
        f"{available / 2**30:.3g} GiB of memory available; at most N = {fits} samples fit"
    )


def as_rng(name: str, rng: Any) -> np.random.Generator:
    """Return a :class:`numpy.random.Generator` from a Generator or an integer seed."""
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool) and rng >= 0:
        return np.random.default_rng(int(rng))
    raise ValidationError(
        name, f"expected a numpy.random.Generator or a non-negative integer seed, got {rng!r}"
    )


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (numpy's and scipy's may span several), for a one-line error."""
    return " ".join(str(exc).split())


def call_checked(
    name: str, func: Any, args: tuple, shape: tuple[int, ...], where: str = "at the origin"
) -> np.ndarray:
    """Call a user function once and check that it returns a finite array of ``shape``."""
    try:
        out = np.asarray(func(*args), dtype=float)
    except Exception as exc:  # a user callback: report which one failed and why
        raise ValidationError(name, f"calling it {where} raised {type(exc).__name__}: {one_line(exc)}") from exc
    if out.shape != shape:
        raise ValidationError(name, f"expected a result of shape {shape} {where}, got shape {out.shape}")
    if not np.all(np.isfinite(out)):
        raise ValidationError(name, f"returned non-finite values {out} {where}")
    return out
