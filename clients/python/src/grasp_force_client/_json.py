"""What the client sends, made plain JSON: numpy arrays (and any other sequence) where a
vector or a matrix goes, without depending on numpy.

A problem built by a planner holds numpy arrays (`position=np.array([...])`, a Jacobian
as a 3 x k array) and numpy scalars (`np.float64`, `np.int64`); the standard `json`
module refuses both. They are recognised by their methods, not their type: anything with
`tolist()` (a numpy array, a numpy scalar, an `array.array`-like) is taken through it,
any other non-string sequence or iterable (a tuple, a `range`, a generator) becomes a
list, and a scalar with `item()` its Python value. Mappings keep their keys.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any


def plain(value: Any) -> Any:
    """`value` with every array, sequence and numpy scalar made a list or a number."""
    if value is None or isinstance(value, (str, bool, int, float)):
        return value
    if isinstance(value, Mapping):
        return {key: plain(item) for key, item in value.items()}
    # numpy arrays and scalars: `tolist()` gives nested lists of Python numbers (a
    # 0-d array or a scalar gives the number itself).
    tolist = getattr(value, "tolist", None)
    if callable(tolist):
        return plain(tolist())
    item = getattr(value, "item", None)
    if callable(item) and not isinstance(value, Iterable):
        return plain(item())
    if isinstance(value, (bytes, bytearray)):
        # Not a vector: left for json to refuse, as it would without this module.
        return value
    if isinstance(value, Iterable):
        return [plain(element) for element in value]
    return value
