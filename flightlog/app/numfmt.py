"""Numbers for people: the one place the app turns a number into text.

Every formatter shares one rule for what is missing (:func:`finite`: None, NaN, +-inf, booleans
and non-numbers) and says what it prints instead (``missing``). The variants are the ones the
pages and terminal tables really need:

==================  ============================================  ===================
function            output                                        used for
==================  ============================================  ===================
:func:`significant` ``digits`` significant figures                every other one
:func:`number`      significant figures, integers with commas     report cells
:func:`short`       significant figures without trailing zeros    verdict values
:func:`fixed`       a fixed number of decimals (optional width)   times, seconds
:func:`percent`     a fraction 0..1 as a whole percentage         coverage
:func:`exact`       ``repr`` of the float ("" when missing)       ``data-value``
:func:`param`       integers as integers, else 6 significant      parameter values
:func:`p_value`     2 significant, scientific below 0.001         p-values
:func:`duration`    ``12 min 34.2 s``                             durations
:func:`size`        ``3.0 MiB``                                   file sizes
==================  ============================================  ===================
"""

from __future__ import annotations

import math
from numbers import Integral, Real
from typing import Any

#: what the report prints for a missing value
DASH = "\u2014"


def finite(value: Any) -> int | float | None:
    """``value`` as a plain ``int`` or ``float`` when it is a finite number, else None.

    Booleans, strings, None, NaN and +-inf are all "missing". NumPy scalars count as numbers.
    """
    if isinstance(value, bool) or not isinstance(value, Real):
        return None
    if isinstance(value, Integral):
        return int(value)
    v = float(value)
    return v if math.isfinite(v) else None


def significant(value: float, digits: int = 4, *, smallest_fixed_exponent: int = -4) -> str:
    """``value`` with ``digits`` significant figures.

    Fixed notation for magnitudes ``10**smallest_fixed_exponent`` up to below ``1e6``,
    scientific notation outside; zero is ``"0"``. ``value`` must be finite.
    """
    v = float(value)
    if v == 0:
        return "0"
    magnitude = math.floor(math.log10(abs(v)))
    if magnitude >= 6 or magnitude < smallest_fixed_exponent:
        return f"{v:.{max(digits - 1, 0)}e}"
    return f"{v:.{max(digits - 1 - magnitude, 0)}f}"


def number(value: Any, digits: int = 4, *, missing: str = DASH, smallest_fixed_exponent: int = -4,
           group_integers: bool = True) -> str:
    """``digits`` significant figures (see :func:`significant`); integers in full with thousands
    separators (``group_integers``); ``missing`` for a missing value."""
    v = finite(value)
    if v is None:
        return missing
    if group_integers and isinstance(v, int):
        return f"{v:,}"
    return significant(v, digits, smallest_fixed_exponent=smallest_fixed_exponent)


def short(value: Any, digits: int = 4, *, missing: str = DASH) -> str:
    """``digits`` significant figures without trailing zeros (``5.0`` -> ``"5"``, ``0.300`` ->
    ``"0.3"``, ``18.42297`` -> ``"18.42"``); scientific notation as :func:`significant`."""
    v = finite(value)
    if v is None:
        return missing
    text = significant(v, digits)
    if "e" in text:
        mantissa, exponent = text.split("e")
        return (mantissa.rstrip("0").rstrip(".") if "." in mantissa else mantissa) + "e" + exponent
    return text.rstrip("0").rstrip(".") if "." in text else text


def fixed(value: Any, decimals: int, *, missing: str = DASH, width: int = 0) -> str:
    """``value`` with ``decimals`` decimals, right-aligned in ``width`` characters."""
    v = finite(value)
    if v is None:
        return missing
    return f"{float(v):{width}.{decimals}f}"


def percent(fraction: Any, *, missing: str = DASH) -> str:
    """A fraction 0..1 as a whole percentage (``0.25`` -> ``"25%"``)."""
    v = finite(fraction)
    if v is None:
        return missing
    return f"{float(v) * 100:.0f}%"


def exact(value: Any) -> str:
    """The exact value as text (``repr`` of the float), ``""`` when missing: for ``data-value``."""
    v = finite(value)
    return "" if v is None else repr(float(v))


def param(value: Any, *, missing: str = "nan") -> str:
    """A parameter value: integer values (below 1e9) as integers, others with 6 significant
    figures in ``%g`` style (``0.135``, ``4.5``, ``1048575``, ``1.5e-05``)."""
    v = finite(value)
    if v is None:
        return missing
    if float(v).is_integer() and abs(v) < 1e9:
        return str(int(v))
    return f"{float(v):.6g}"


def p_value(value: Any, *, missing: str = "-") -> str:
    """A p-value: 2 significant digits, scientific below 0.001."""
    v = finite(value)
    if v is None:
        return missing
    return f"{v:.2g}" if v >= 1e-3 else f"{v:.1e}"


def duration(seconds: Any) -> str:
    """``754.2`` -> ``"12 min 34.2 s"``; missing -> ``"unknown"``."""
    v = finite(seconds)
    if v is None:
        return "unknown"
    if v < 60:
        return f"{v:.1f} s"
    minutes, rest = divmod(v, 60)
    if minutes < 60:
        return f"{int(minutes)} min {rest:.1f} s"
    hours, minutes = divmod(minutes, 60)
    return f"{int(hours)} h {int(minutes)} min {rest:.0f} s"


def size(n_bytes: int) -> str:
    """``3146291`` -> ``"3.0 MiB"``."""
    value = float(n_bytes)
    for unit in ("B", "KiB", "MiB"):
        if value < 1024:
            return f"{value:.0f} {unit}" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1024
    return f"{value:.1f} GiB"
