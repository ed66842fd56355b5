"""Unit spellings in a logged file's column names (``tau_applied1 [Nm]``), compared by meaning.

Loggers, spreadsheets and drive vendors spell one unit many ways: ``N m``, ``Nm``, ``N·m``,
``N*m``, ``N.m``, ``N-m``; ``rad/s^2``, ``rad/s²``, ``rad s^-2``, ``rad·s⁻²``, ``rad/s/s``,
``rad/s2`` (UCUM's bare exponent); ``sec`` for ``s``. `same_unit` reads each as a product of
symbols with integer powers and compares the products, so every spelling of export's unit is
taken and a genuinely different one (``deg``, ``mNm``, ``ms``, ``rad/s`` for an acceleration)
is not: no scale factor is ever applied, a prefix is simply an unknown symbol. Symbols are
case-sensitive, as in SI (``mN`` is not ``MN``).
"""

from __future__ import annotations

import re
from collections import Counter

# the symbols a column of collect's may carry, and the spellings that mean one or a product
_SYMBOLS = {"rad": {"rad": 1}, "s": {"s": 1}, "sec": {"s": 1}, "m": {"m": 1}, "N": {"N": 1},
            "Nm": {"N": 1, "m": 1}}
_SUPERSCRIPT = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹⁻⁺", "0123456789-+")
# one factor: a symbol, then an optional power (^2, **-1, ^(-2), 2, -1), the whole perhaps in
# parentheses (rad/(s^2))
_FACTOR = re.compile(r"(?P<open>\(\s*)?(?P<symbol>[A-Za-z]+)"
                     r"(?:\s*(?:\^|\*\*)\s*(?:(?P<power>[+-]?\d+)|\(\s*(?P<wrapped>[+-]?\d+)\s*\))"
                     r"|(?P<bare>[+-]?\d+))?(?(open)\s*\))")
_TIMES = re.compile(r"\s*(?:[·⋅*.×-]|\s)\s*")
_DIVIDE = re.compile(r"\s*/\s*")


def parse(unit: str) -> dict[str, int] | None:
    """``unit`` as {symbol: power} (powers summed, zeros dropped), or None when it is not a
    product of known symbols (an unknown symbol, a prefix, a scale factor, stray text)."""
    text = re.sub(r"[⁰¹²³⁴⁵⁶⁷⁸⁹⁻⁺]+", lambda m: "^" + m.group().translate(_SUPERSCRIPT),
                  unit.strip().replace("−", "-"))
    powers: Counter[str] = Counter()
    pos, sign = 0, 1
    while True:
        factor = _FACTOR.match(text, pos)
        if factor is None or factor["symbol"] not in _SYMBOLS:
            return None
        power = int(factor["power"] or factor["wrapped"] or factor["bare"] or 1)
        for symbol, n in _SYMBOLS[factor["symbol"]].items():
            powers[symbol] += sign * n * power
        pos = factor.end()
        if pos == len(text):
            return {s: n for s, n in powers.items() if n}
        # "/" divides by the next factor only (rad/s/s is rad·s⁻²), as read left to right
        divide = _DIVIDE.match(text, pos)
        times = None if divide else _TIMES.match(text, pos)
        if divide is None and times is None:
            return None
        sign = -1 if divide else 1
        pos = (divide or times).end()


def same_unit(given: str, expected: str) -> bool:
    """Whether ``given`` spells ``expected`` (both as `parse` reads them)."""
    ours = parse(expected)
    return ours is not None and parse(given) == ours
