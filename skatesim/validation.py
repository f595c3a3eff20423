"""One way to check input: typed checks that raise one message naming the thing.

Every constructor and command-line argument in skatesim checks its input with
these helpers, so a bad value always reads the same way:

    <where>: <kind> '<name>' = <value> <why>

(``kind`` is "field" for dataclass fields, "argument" for function arguments).
Each check returns the value converted to a plain Python type (numpy scalars
become int or float), so a checked value can be stored and dumped to YAML.
The error class is the caller's (``DescriptionError``, plain ``ValueError``);
:func:`arg_type` turns a check into an argparse ``type=`` for the CLIs.
"""
from __future__ import annotations

import argparse
import math
import numbers
from typing import Callable, NoReturn, Sequence

import numpy as np


def plain(value):
    """numpy scalars and arrays as plain Python values, for messages and files."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def fail(where: str, name: str, value, why: str, error: type[Exception] = ValueError,
         kind: str = "field") -> NoReturn:
    """Raise ``error`` with the one message format: where, which field, its value, why
    (``why`` is also kept on the exception, for messages that name the field otherwise)."""
    exc = error(f"{where}: {kind} '{name}' = {plain(value)!r} {why}")
    exc.why = why
    raise exc


def _bounds_text(minimum, maximum, open_min: bool) -> str:
    if minimum is not None and maximum is not None:
        return f"in {'(' if open_min else '['}{minimum}, {maximum}]"
    if minimum is not None:
        return f"{'>' if open_min else '>='} {minimum}"
    return f"<= {maximum}"


def number(where: str, name: str, value, *, minimum: float | None = None, maximum: float | None = None,
           open_min: bool = False, error: type[Exception] = ValueError, kind: str = "field") -> float:
    """A finite real number (not a bool, not complex) within optional bounds;
    ``open_min`` makes the lower bound exclusive (``> minimum``)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        fail(where, name, value, "must be a real number", error, kind)
    v = float(value)
    if not math.isfinite(v):
        fail(where, name, value, "must be finite", error, kind)
    low_bad = minimum is not None and (v <= minimum if open_min else v < minimum)
    if low_bad or (maximum is not None and v > maximum):
        fail(where, name, value, f"must be {_bounds_text(minimum, maximum, open_min)}", error, kind)
    return v


def integer(where: str, name: str, value, *, minimum: int | None = None, maximum: int | None = None,
            error: type[Exception] = ValueError, kind: str = "field") -> int:
    """An integer (Python or numpy, not a bool, not a float) within optional bounds."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        fail(where, name, value, "must be an integer", error, kind)
    v = int(value)
    if (minimum is not None and v < minimum) or (maximum is not None and v > maximum):
        fail(where, name, value, f"must be an integer {_bounds_text(minimum, maximum, False)}", error, kind)
    return v


def vector(where: str, name: str, value, n: int, error: type[Exception] = ValueError,
           kind: str = "field") -> tuple[float, ...]:
    """A sequence of ``n`` finite real numbers, as a tuple of floats."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        fail(where, name, value, f"must have {n} components", error, kind)
    if arr.shape != (n,):
        fail(where, name, value, f"must have {n} components", error, kind)
    if arr.dtype.kind not in "iuf":
        fail(where, name, value, "must hold real numbers", error, kind)
    if not np.all(np.isfinite(arr)):
        fail(where, name, value, "must be finite", error, kind)
    return tuple(float(v) for v in arr)


def interval(where: str, name: str, value, *, minimum: float | None = None, open_min: bool = False,
             strict: bool = False, error: type[Exception] = ValueError, kind: str = "field") -> tuple[float, float]:
    """A finite (low, high) pair with low <= high (low < high if ``strict``),
    both within the lower bound if one is given."""
    lo, hi = vector(where, name, value, 2, error, kind)
    if lo > hi or (strict and lo == hi):
        fail(where, name, value, f"must be a (low, high) pair with low {'<' if strict else '<='} high", error, kind)
    if minimum is not None and (lo <= minimum if open_min else lo < minimum):
        fail(where, name, value, f"must be {_bounds_text(minimum, None, open_min)}", error, kind)
    return lo, hi


def choice(where: str, name: str, value, options: Sequence, error: type[Exception] = ValueError,
           kind: str = "field"):
    """One of ``options``."""
    if value not in tuple(options):
        fail(where, name, value, f"must be one of {tuple(options)}", error, kind)
    return value


def distinct_items(where: str, name: str, values, check: Callable, error: type[Exception] = ValueError,
                   kind: str = "field") -> tuple:
    """A non-empty list or tuple (a string or a bare number is refused, not iterated), each item
    passed through ``check(item)`` and named once, as a tuple."""
    if not isinstance(values, (list, tuple)) or not values:
        fail(where, name, values, "must be a non-empty list or tuple", error, kind)
    items = tuple(check(x) for x in values)
    if len(set(items)) != len(items):
        fail(where, name, items, "must name each one once", error, kind)
    return items


def arg_type(check: Callable, parse: Callable = float, **bounds) -> Callable[[str], object]:
    """An argparse ``type=`` that parses text with ``parse`` then applies ``check``
    (:func:`number` or :func:`integer` with ``bounds``); errors become one usage line."""
    what = "an integer" if parse is int else "a number"

    def convert(text: str):
        try:
            value = parse(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        try:
            return check("argument", "value", value, **bounds)
        except ValueError as e:
            raise argparse.ArgumentTypeError(f"{text!r} {getattr(e, 'why', e)}") from None
    convert.__name__ = f"{check.__name__}_arg"
    return convert


def positive_int_arg() -> Callable[[str], int]:
    """argparse type: an integer >= 1."""
    return arg_type(integer, int, minimum=1)
