"""Validation of user input: every bad value gets an error that names it and the rule it breaks.

A wrong type is a TypeError, a value of the right type outside its range a ValueError. Numbers
of numpy's types are numbers (``np.float32(0.01)``, ``np.int64(3)``); a bool is not a number, and
a string is never taken for one.
"""

from __future__ import annotations

import difflib
import math
import numbers
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray


def real_number(name: str, value: object) -> float:
    """``value`` as a finite float, or an error naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name}={value!r}: must be a real number, not {type(value).__name__}")
    try:
        number = float(value)
    except OverflowError:  # an int beyond the float range
        number = math.inf
    if not math.isfinite(number):
        raise ValueError(f"{name}={value!r}: must be finite")
    return number


def in_range(
    name: str, value: object, low: float, high: float, unit: str = "", low_open: bool = True
) -> float:
    """A real number in ``(low, high]`` (``[low, high]`` if not ``low_open``)."""
    number = real_number(name, value)
    above = number > low if low_open else number >= low
    if not (above and number <= high):
        bracket = "(" if low_open else "["
        interval = f"{bracket}{low:g}, {high:g}] {unit}".rstrip()
        raise ValueError(f"{name}={value!r}: must lie in {interval}")
    return number


def integer(name: str, value: object, low: int, high: int | None = None) -> int:
    """``value`` as an int in ``[low, high]``; numpy's integers are integers, a bool is not."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name}={value!r}: must be an integer, not {type(value).__name__}")
    number = int(value)
    if number < low:
        raise ValueError(f"{name}={value!r}: must be >= {low}")
    if high is not None and number > high:
        raise ValueError(f"{name}={value!r}: must be <= {high:,}")
    return number


def flag(name: str, value: object) -> bool:
    """``value`` if it is a bool (or numpy's): ``"no"`` or ``1`` is not taken for one."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name}={value!r}: must be True or False, not {type(value).__name__}")
    return bool(value)


def choice(name: str, value: object, options: Sequence[str]) -> str:
    """``value`` if it is one of ``options`` (a TypeError if it is not even a string)."""
    if not isinstance(value, str):
        raise TypeError(f"{name}={value!r}: must be one of {tuple(options)}")
    if value not in options:
        raise ValueError(f"{name}={value!r}: must be one of {tuple(options)}")
    return value


def mapping(name: str, value: object) -> dict[str, object]:
    """``value`` as a dict with string keys; None is an empty one."""
    if value is None:
        return {}
    if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
        raise TypeError(f"{name}={value!r}: must be a dict with string keys, or None")
    return dict(value)


def seed(value: object) -> int | None:
    """A reset seed: None or an integer >= 0 (numpy's too), as a Python int."""
    return None if value is None else integer("seed", value, 0)


def validated_action(action: ArrayLike) -> float:
    """The single command in ``action`` as a float; ``ValueError`` if malformed or non-finite."""
    if type(action) is np.ndarray and action.shape == (1,) and action.dtype.kind == "f":
        u = float(action[0])  # the common case, kept fast
        if math.isfinite(u):
            return u
    arr = numeric_array("action", action)
    if arr.shape not in ((1,), ()):
        raise ValueError(f"action must hold one command u = tan(delta), got shape {arr.shape}")
    u = float(arr.reshape(()))
    if not math.isfinite(u):
        raise ValueError(f"action must be finite, got {u}: a NaN or inf command is never applied")
    return u


def numeric_array(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """``value`` as a float64 array if it holds real numbers; a string or a bool is not one."""
    try:
        arr = np.asarray(value)
    except (ValueError, TypeError) as error:  # ragged nesting
        raise ValueError(f"{name} must be an array of real numbers, got {value!r}") from error
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"{name} must hold real numbers, got {value!r} (dtype {arr.dtype})")
    return arr.astype(np.float64)


def reset_options(options: dict[str, Any] | None, known: tuple[str, ...]) -> dict[str, Any]:
    """``options`` as a dict, or an error for a name not in ``known`` or for both a ``state``
    and an ``init_set`` (a set to draw from means nothing when the state is given)."""
    options = mapping("options", options)
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise ValueError(f"reset options {unknown}: known are {list(known)}")
    if "state" in options and "init_set" in options:
        raise ValueError("reset options: give a 'state' or an 'init_set' to draw it from, not both")
    return options


def reset_mask(mask: object, num_envs: int) -> NDArray[np.bool_]:
    """Gymnasium's ``reset_mask``: a boolean array of shape ``(num_envs,)``; all if None."""
    if mask is None:
        return np.ones(num_envs, dtype=bool)
    arr = np.asarray(mask)
    if arr.dtype != np.bool_ or arr.shape != (num_envs,):
        raise ValueError(
            f"reset_mask must be a boolean array of shape ({num_envs},), got dtype "
            f"{arr.dtype} and shape {arr.shape} (indices are not a mask)"
        )
    return arr


def validated_actions(actions: ArrayLike, num_envs: int) -> NDArray[np.float64]:
    """The commands of a batch of actions ``(N, 1)`` (or ``(N,)``) as ``(N,)``; an error if the
    shape is another or the values are not finite numbers."""
    arr = numeric_array("actions", actions)
    if arr.shape not in ((num_envs, 1), (num_envs,)):
        raise ValueError(
            f"actions must have shape ({num_envs}, 1), one command per env; got {arr.shape}"
        )
    arr = arr.reshape(num_envs)
    if not np.isfinite(arr).all():
        bad = np.flatnonzero(~np.isfinite(arr))
        raise ValueError(f"actions must be finite; envs {bad[:10].tolist()} got {arr[bad[:10]]}")
    return arr


def known_names(owner: str, given: Iterable[str], groups: Mapping[str, Sequence[str]]) -> None:
    """A TypeError for each name of ``given`` in none of ``groups`` (``{"gains": (...), ...}``),
    with the nearest known name as a suggestion and every group listed."""
    known = [name for names in groups.values() for name in names]
    unknown = sorted(set(given) - set(known))
    if not unknown:
        return
    hints = []
    for name in unknown:
        close = nearest(name, known)
        hints.append(f"{name!r} (did you mean {close!r}?)" if close else repr(name))
    takes = "; ".join(f"{label} {list(names)}" for label, names in groups.items() if names)
    plural = "s" if len(unknown) > 1 else ""
    raise TypeError(f"{owner} got unknown argument{plural} {', '.join(hints)}; it takes {takes}")


def nearest(name: str, known: Sequence[str]) -> str | None:
    """The name of ``known`` that ``name`` most likely misspells, whatever its case (``v`` for
    ``V``, ``TRACK_LCCBF`` for ``track_lccbf``); None when none is close."""
    by_case = {str(k).lower(): str(k) for k in known}
    close = difflib.get_close_matches(str(name).lower(), list(by_case), n=1)
    return by_case[close[0]] if close else None
