"""The vocabulary of scene schemas: key types and the marker of required keys.

A schema maps each key of a table to (type, default, check): check is (lo, hi) for
numbers (open unless a third element says "closed"; integers closed), a tuple of allowed
strings for choices, or None. Required keys have the default :data:`REQUIRED`.
"""

from __future__ import annotations

REQUIRED = object()
NUM, INT, STR, BOOL, VEC2, LIST = "number", "integer", "string", "true/false", "[x, y]", "list"
