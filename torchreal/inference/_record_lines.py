"""One line of a CSV record: its text checked, its fields split and read, its faults named.

A record's CSV file is UTF-8 (or ASCII) text: a line holding a NUL byte, bytes that are not
UTF-8 or a UTF-16 byte-order mark is refused, naming the line, before it is parsed. Numbers are
plain ASCII decimals (``1.5e-3``, ``nan``, ``inf``): Python's ``float`` also reads ``1_0`` as
10 and other scripts' digits, which a record never means, so a line that parses only that way
is refused. A decimal comma (``0,01;1,5``, ``"1,5"``, ``0,01`` read as the two numbers 0 and 1)
is named as such where it shows, and hinted at where it might be (every line two whole numbers).
"""

from __future__ import annotations

import csv
import re

__all__ = ["COMMA_HINT", "LineError", "check_text", "is_integer_pair", "read_fields"]

# Bytes that are not UTF-8, decoded with errors="surrogateescape", become U+DC80..U+DCFF.
_NOT_UTF8 = re.compile("[\udc80-\udcff]")
_UTF16_MARKS = ("\udcff\udcfe", "\udcfe\udcff")  # FF FE and FE FF, undecodable as UTF-8
# The characters of a line that is meant as numbers, however malformed: such a line is data,
# never a header.
_NUMBER_CHARS = frozenset("0123456789+-.,;:eE \t\"'_")
# A whole number written with a leading zero ("01"): the fraction of a decimal comma.
_LEADING_ZERO = re.compile(r"[+-]?0\d+")
_FORMAT = "expected 'value' or 'time,value' with '.' decimals"

COMMA_HINT = (
    "; every line reads as two whole numbers 'a,b': if they are decimals written with a comma, "
    "write them with a point ('0.5' for '0,5')"
)


class LineError(ValueError):
    """A line of a record that cannot be read; the caller adds the file's path."""


def check_text(number: int, raw: str) -> None:
    """Refuse line ``number`` (1-based) if its text ``raw`` is not text: UTF-16, or NUL bytes.

    Bytes that are not UTF-8 are refused where they are read as data (:func:`read_fields`); a
    header or comment in Latin-1 (a unit with a superscript two) is skipped like any other.

    Raises:
        LineError: a UTF-16 byte-order mark (line 1) or a NUL byte.
    """
    if number == 1 and raw.startswith(_UTF16_MARKS):
        raise LineError(
            "the file is UTF-16 text (its byte-order mark); expected UTF-8 or ASCII text: save "
            "the record as UTF-8"
        )
    if "\x00" in raw:
        raise LineError(
            f"line {number} holds a NUL byte at character {raw.index(chr(0)) + 1}: a binary "
            "file, or text in UTF-16 or UTF-32? expected UTF-8 or ASCII text"
        )


def _split(text: str) -> list[str]:
    """The fields of a stripped line: comma separated, or whitespace without a comma."""
    if '"' in text and "," in text:  # quoted fields may hold commas
        return [f.strip() for f in next(csv.reader([text], skipinitialspace=True))]
    if "," in text:
        return [f.strip() for f in text.split(",")]
    return [f.strip('"') for f in text.split()]


def read_fields(number: int, text: str, *, first: bool) -> list[float] | None:
    """The numbers of line ``number`` (stripped ``text``), or ``None`` for a header.

    Only the ``first`` line of data may be a header: a line that does not parse and holds a
    character no number does (a letter, say). A header after the first rows is named as such.

    Raises:
        LineError: a line that does not parse, parses only as Python reads numbers, or holds
            a decimal comma, naming the line and what is wrong with it.
    """
    fields = _split(text)
    try:
        row = [float(f) for f in fields]
    except ValueError:
        if first and not set(text) <= _NUMBER_CHARS:
            return None
        raise LineError(_why_not_numeric(number, text, fields)) from None
    if "_" in text or not text.isascii():
        raise LineError(
            f"line {number} is read as {row} only by Python's rules (digit-grouping underscores "
            f"or non-ASCII digits), received {text!r}; {_FORMAT}"
        )
    if (
        len(fields) == 2
        and "," in text
        and is_integer_pair(fields)
        and _LEADING_ZERO.fullmatch(fields[1])
    ):
        raise LineError(
            f"line {number} reads {text!r} as the two numbers {fields[0]} and "
            f"{int(fields[1])}: a decimal comma? write decimals with a point "
            f"('{fields[0]}.{fields[1]}') and separate time and value with ','"
        )
    return row


def is_integer_pair(fields: list[str]) -> bool:
    """Whether two fields are whole numbers of digits alone (``"0", "5"``), signs allowed."""
    return all(f.lstrip("+-").isdigit() and f.isascii() for f in fields)


def _why_not_numeric(number: int, text: str, fields: list[str]) -> str:
    """The message for line ``number`` that does not parse as numbers."""
    start = f"line {number} is not numeric"
    bad = _NOT_UTF8.search(text)
    if bad is not None:
        return (
            f"line {number} is not UTF-8 text (byte 0x{ord(bad[0]) - 0xDC00:02x} at character "
            f"{bad.start() + 1}): a binary file, or text in another encoding? expected UTF-8 "
            "or ASCII text"
        )
    decimal = [f for f in fields if "," in f and _parses(f.replace(",", ".", 1))]
    if decimal:
        return (
            f"{start}: {decimal[0]!r} holds a decimal comma, received {text!r}; write decimals "
            f"with a point ({decimal[0].replace(',', '.', 1)!r})"
        )
    if ";" in text:
        comma = " and decimals with a comma" if "," in text else ""
        return (
            f"{start}: its fields are separated by ';'{comma}, received {text!r}; {_FORMAT}, "
            "fields separated by ',' or whitespace"
        )
    if not any(_parses(f) for f in fields) and not set(text) <= _NUMBER_CHARS:
        return (
            f"{start}, received {text!r}: a header after the first rows? (a header may only "
            f"come first: two records joined in one file?); {_FORMAT}"
        )
    return f"{start} ({_FORMAT}), received {text!r}"


def _parses(field: str) -> bool:
    try:
        float(field)
    except ValueError:
        return False
    return field.isascii() and "_" not in field
