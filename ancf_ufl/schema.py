"""The vocabulary of scene schemas: key types and the marker of required keys.

A schema maps each key of a table to (type, default, check): check is (lo, hi) or
(lo, hi, brackets) for numbers (brackets "()", "[]", "[)" or "(]": open for numbers and
closed for integers unless given, :func:`brackets`), a tuple of allowed strings for
choices, or None. Required keys have the default :data:`REQUIRED`.
"""

from __future__ import annotations

REQUIRED = object()
NUM, INT, STR, BOOL, VEC2, LIST = "number", "integer", "string", "true/false", "[x, y]", "list"


def brackets(typ, check) -> str:
    """The interval brackets of a number's check: "()", "[]", "[)" or "(]"."""
    return check[2] if len(check) > 2 else "[]" if typ == INT else "()"
