"""Edit-spec models of the advanced sections (paper §4).  Owned by the advanced-editing area.

Initial permissive versions; the advanced area replaces them with validated models.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict

__all__ = ["FootprintsSpec", "PathSpec", "MixingSpec", "FilterSpec", "MorphSpec"]


class _Section(BaseModel):
    model_config = ConfigDict(extra="allow")


class FootprintsSpec(_Section):
    pass


class PathSpec(_Section):
    pass


class MixingSpec(_Section):
    pass


class FilterSpec(_Section):
    pass


class MorphSpec(_Section):
    pass
