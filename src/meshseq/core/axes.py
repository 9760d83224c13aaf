"""Up axes, in one vocabulary: names, parsing, the up vector and the rotation between two up axes.

A scene's up axis is one of ``UP_AXES`` ("+Y" is glTF's, Alembic's and the default; Blender data is
"+Z").  :func:`parse_up` takes what users and files write ("+Y", "-z", "Y", "y") to the canonical
name; every reader, writer, the sequence and the spec's ``up`` fields go through it.

>>> parse_up("-z"), parse_up("Y")
('-Z', '+Y')
>>> rotation_between("+Z", "+Y") @ up_vector("+Z")
array([0., 1., 0.])
"""

from __future__ import annotations

import numpy as np

from .errors import UsageError

__all__ = ["UP_AXES", "parse_up", "known_up", "up_value", "up_vector", "up_basis", "rotation_between", "to_y_up", "up_from_token"]

#: the six up-axis names, canonical spelling
UP_AXES = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")

_INDEX = {"X": 0, "Y": 1, "Z": 2}

#: a proper rotation taking each up axis to +Y (integer entries: applying it is exact)
_TO_Y_UP = {
    "+Y": np.eye(3),
    "+Z": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),  # (x, y, z) -> (x, z, -y), as Blender's Y-up exports
    "-Z": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),
    "-Y": np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]]),
    "+X": np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]),
    "-X": np.array([[0.0, 1, 0], [-1, 0, 0], [0, 0, 1]]),
}

#: the up axis a ``Y`` / ``Z`` token names (USD ``upAxis``)
_TOKENS = {"Y": "+Y", "Z": "+Z"}


def parse_up(value, where: str = "up") -> str:
    """The canonical name ("+X" ... "-Z") of an up axis written as "+Y", "-z", "Y" or "y".

    Raises
    ------
    UsageError
        Anything else, naming ``where`` (an argument, a key) and what was expected.
    """
    text = str(value).strip().upper() if isinstance(value, str) else None
    if text in ("X", "Y", "Z"):
        text = "+" + text
    if text not in UP_AXES:
        raise UsageError(f"{where}: expected one of {' '.join(UP_AXES)}, got {value!r}")
    return text


def known_up(value) -> str | None:
    """:func:`parse_up` for readers: the canonical name, or None when ``value`` names no up axis (the
    reader raises its own FormatError naming the file and key)."""
    try:
        return parse_up(value)
    except UsageError:
        return None


def up_value(value) -> str:
    """:func:`parse_up` raising ``ValueError`` (what a pydantic ``BeforeValidator`` turns into a key-path
    error): the spec's ``up`` fields can take the vocabulary of the sequence with it."""
    up = known_up(value)
    if up is None:
        raise ValueError(f"expected one of {' '.join(UP_AXES)}, got {value!r}")
    return up


def up_vector(up) -> np.ndarray:
    """The unit vector ``(3,)`` of an up axis."""
    up = parse_up(up)
    u = np.zeros(3)
    u[_INDEX[up[1]]] = 1.0 if up[0] == "+" else -1.0
    return u


def up_basis(up) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(u, e1, e2)``: the up vector and the two remaining world axes in order (``x, z`` for "+Y"),
    so 2-D ground points ``(a, b)`` mean ``a e1 + b e2``."""
    up = parse_up(up)
    k = _INDEX[up[1]]
    rest = [i for i in range(3) if i != k]
    return up_vector(up), np.eye(3)[rest[0]], np.eye(3)[rest[1]]


def to_y_up(up) -> np.ndarray:
    """The proper rotation ``(3, 3)`` (integer entries) turning the up axis ``up`` into +Y (a new array)."""
    return _TO_Y_UP[parse_up(up)].copy()


def rotation_between(source, target) -> np.ndarray:
    """The proper rotation ``(3, 3)`` (integer entries) taking the up axis ``source`` onto ``target``:
    ``to_y_up(target).T @ to_y_up(source)`` (for ``target = "+Y"`` exactly :func:`to_y_up`)."""
    return _TO_Y_UP[parse_up(target)].T @ _TO_Y_UP[parse_up(source)]


def up_from_token(token, default: str = "+Y") -> str:
    """The up axis of a USD ``upAxis`` token ("Y" / "Z"); ``default`` for anything else."""
    return _TOKENS.get(str(token), default)
