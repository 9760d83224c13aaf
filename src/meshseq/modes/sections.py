"""Edit-spec models of the advanced sections (paper §4).  Owned by the advanced-editing area.

Each class is one optional section of :class:`meshseq.spec.models.EditSpec` (each mode package registers its own):
``footprints``, ``path``, ``mixing``, ``filter`` and ``morph``.  All are strict
(``extra="forbid"``), so a misspelt key is a :class:`~meshseq.errors.SpecError`
naming the key path.  Handles are referred to by the names given in the spec's
``handles`` table; sequences in other files by a path relative to the spec.

The documentation of every key is in ``docs/edit-spec.md`` (advanced sections)
and ``docs/advanced.md``.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Optional, Union

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, Strict, field_validator, model_validator

__all__ = [
    "FootprintsSpec",
    "PathSpec",
    "MixingSpec",
    "FilterSpec",
    "MorphSpec",
    "TerrainSpec",
    "DetectSpec",
    "FootprintEdit",
    "Rotate",
    "SourceHandle",
    "MixPair",
    "MorphConstraint",
    "UP_AXES",
]

UP_AXES = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")
UpAxis = Literal["+X", "-X", "+Y", "-Y", "+Z", "-Z"]
#: largest absolute value of a number (the same bound as the core spec's, meshseq.spec.models.MAX_ABS)
MAX_ABS = 1e9


def _finite(x):
    """No bool, no string, nothing infinite or absurdly large: what a number in a spec may be."""
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(float(x)):
        raise ValueError(f"expected a finite number, got {x!r}")
    if abs(float(x)) > MAX_ABS:
        raise ValueError(f"expected a number within ±{MAX_ABS:g}, got {float(x):g}")
    return float(x)


#: a finite number: an int or a float, not a bool or a string
Num = Annotated[float, BeforeValidator(_finite)]
#: an integer (not a bool, a float or a string)
Int = Annotated[int, Strict()]
Bool = Annotated[bool, Strict()]
Str = Annotated[str, Strict()]
Vec3 = tuple[Num, Num, Num]
Vec2 = tuple[Num, Num]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=False, validate_assignment=True)


class DetectSpec(_Section):
    """How footprints are detected on foot handles (§4.1).

    A frame is *still* when the handle centroid moves less than
    ``speed_threshold`` × bounding-box diagonal per frame (the smaller of the
    forward and backward step); runs of still frames separated by at most
    ``merge_gap`` moving frames merge, and runs shorter than ``min_frames`` are
    dropped.
    """

    speed_threshold: Num = Field(0.001, gt=0, le=1)
    min_frames: Int = Field(3, ge=1, le=1_000_000)
    merge_gap: Int = Field(1, ge=0, le=1_000_000)


class Rotate(_Section):
    """A rotation by ``degrees`` about ``axis`` (world axis, through the footprint centre)."""

    axis: Vec3 = (0.0, 1.0, 0.0)
    degrees: Num = Field(0.0, ge=-3600, le=3600)

    @field_validator("axis")
    @classmethod
    def _nonzero(cls, v):
        if sum(c * c for c in v) <= 1e-24:
            raise ValueError("expected a non-zero axis vector, got (0, 0, 0)")
        return v


class FootprintEdit(_Section):
    """Move / rotate one footprint (``index``) or all (``index`` omitted) of a handle."""

    handle: Str
    index: Optional[Int] = Field(None, ge=0, description="footprint number (0-based, in time order); all when omitted")
    translate: Optional[Vec3] = None
    position: Optional[Vec3] = Field(None, description="absolute new footprint centre (only with index)")
    rotate: Optional[Rotate] = None

    @model_validator(mode="after")
    def _check(self):
        if self.translate is not None and self.position is not None:
            raise ValueError("give either translate or position, not both")
        if self.position is not None and self.index is None:
            raise ValueError("position needs an index (one footprint); use translate to move all footprints")
        return self


class TerrainSpec(_Section):
    """A terrain to place or project footprints onto.

    ``kind``: ``plane`` (height ``height``), ``stairs`` (steps of ``step_height``
    and ``step_depth`` along ``direction``, the first riser at ``start``, at most
    ``steps`` steps), ``slope`` (rises ``angle_degrees`` along ``direction`` from
    ``start``), ``bumps`` (``amplitude`` × sin·sin with ``wavelength``) or ``obj``
    (a triangle mesh from ``file``, queried by casting rays down along −up).
    ``direction`` is a vector in the ground plane (its up component is ignored).
    """

    kind: Literal["plane", "stairs", "slope", "bumps", "obj"] = "plane"
    height: Num = 0.0
    step_height: Num = Field(0.1, gt=0)
    step_depth: Num = Field(0.4, gt=0)
    steps: Optional[Int] = Field(None, ge=1, le=100_000)
    direction: Vec3 = (1.0, 0.0, 0.0)
    start: Num = 0.0
    angle_degrees: Num = Field(10.0, gt=-80, lt=80)
    amplitude: Num = 0.05
    wavelength: Num = Field(1.0, gt=0)
    file: Optional[Str] = None
    offset: Vec3 = (0.0, 0.0, 0.0)

    @model_validator(mode="after")
    def _check(self):
        if self.kind == "obj" and not self.file:
            raise ValueError("kind 'obj' needs file = path of an OBJ terrain mesh")
        if self.kind != "obj" and self.file:
            raise ValueError(f"file is only used with kind 'obj', got kind {self.kind!r}")
        return self


class FootprintsSpec(_Section):
    """Footprint editing (§4.1): detect, edit, place on a terrain; every footprint frame is a keyframe.

    ``handles`` name the foot handles (from the spec's ``handles`` table).
    ``terrain_mode``: ``project`` keeps each footprint's height above the
    ground and drops it along −up onto the terrain (rotating its up axis onto
    the terrain normal); ``place`` puts the footprint's lowest vertex exactly on
    the surface.  ``body``: ``follow`` adds a ``_body`` handle (the vertices
    not in any handle) that rises and falls with the mean footprint height
    change, interpolated in time, so the creature climbs instead of stretching
    its legs; ``free`` leaves the body to the solver.  ``hold`` names handles
    (a torso) pinned to that body-following pose at every frame.
    """

    handles: list[Str] = Field(..., min_length=1)
    detect: DetectSpec = Field(default_factory=DetectSpec)
    edits: list[FootprintEdit] = Field(default_factory=list)
    terrain: Optional[TerrainSpec] = None
    terrain_mode: Literal["project", "place"] = "project"
    align_normal: Bool = True
    body: Literal["follow", "free"] = "follow"
    hold: list[Str] = Field(default_factory=list,
                            description="handles kept at their (body-following) pose in every frame")
    up: UpAxis = "+Y"


class PathSpec(_Section):
    """Path editing (§4.2): make the sequence follow a new ground path.

    The new path is ``points`` (ground points: 2 numbers are the two ground
    coordinates in the order of the remaining axes, e.g. (x, z) for +Y up; 3
    numbers are projected on the ground) or ``file`` (CSV with 2 or 3 columns,
    or JSON: a list of points or ``{"points": [...]}``).  ``timing``:
    ``keep_speed`` keeps the arc length walked per frame (the gait is
    unchanged; the walk ends early on a longer path or runs on along the end
    tangent on a shorter one), ``scale`` stretches it to cover the new path
    exactly.  ``feet`` name foot handles whose footprints are kept as planted
    constraints; ``hold`` names handles (a torso) that stay exactly on their
    rigidly transformed pose, so the body follows the path and only the legs
    adapt to the averaged footprints.
    """

    points: Optional[list[list[Num]]] = None
    file: Optional[Str] = None
    up: UpAxis = "+Y"
    smoothing: Num = Field(0.02, ge=0, le=10, description="original-path spline smoothing, relative to the diagonal")
    new_smoothing: Num = Field(0.0, ge=0, le=10, description="new-path spline smoothing, relative to its length")
    timing: Literal["keep_speed", "scale"] = "keep_speed"
    feet: list[Str] = Field(default_factory=list)
    hold: list[Str] = Field(default_factory=list,
                            description="handles kept at their path-transformed pose in every frame (e.g. the torso)")
    detect: DetectSpec = Field(default_factory=DetectSpec)

    @field_validator("points")
    @classmethod
    def _points(cls, v):
        if v is None:
            return v
        if len(v) < 2:
            raise ValueError(f"expected at least 2 points, got {len(v)}")
        dims = {len(p) for p in v}
        if not dims <= {2, 3} or len(dims) != 1:
            raise ValueError(f"expected points of 2 or 3 numbers each, got lengths {sorted(dims)}")
        return v

    @model_validator(mode="after")
    def _one_source(self):
        if (self.points is None) == (self.file is None):
            raise ValueError("give exactly one of points or file")
        return self


class SourceHandle(_Section):
    """A handle on the mixing source sequence: ``vertices``, ``group`` or ``sphere``."""

    vertices: Optional[list[Annotated[Int, Field(ge=0)]]] = None
    group: Optional[Str] = None
    sphere: Optional[dict] = Field(None, description="{frame, center, radius}")

    @model_validator(mode="after")
    def _one(self):
        n = sum(x is not None for x in (self.vertices, self.group, self.sphere))
        if n != 1:
            raise ValueError(f"expected exactly one of vertices, group or sphere, got {n}")
        if self.sphere is not None:
            keys = set(self.sphere)
            if not {"center", "radius"} <= keys or not keys <= {"frame", "center", "radius"}:
                raise ValueError(f"sphere: expected keys frame, center, radius, got {sorted(keys)}")
            c, r, f = self.sphere["center"], self.sphere["radius"], self.sphere.get("frame", 0)
            if not isinstance(c, (list, tuple)) or len(c) != 3:
                raise ValueError(f"sphere.center: expected 3 numbers, got {c!r}")
            for x in c:
                _finite(x)
            if _finite(r) <= 0:
                raise ValueError(f"sphere.radius: expected a positive number, got {r!r}")
            if isinstance(f, bool) or not isinstance(f, int) or f < 0:
                raise ValueError(f"sphere.frame: expected a non-negative integer, got {f!r}")
        return self


class MixPair(_Section):
    """One pair of corresponding handles: ``source`` (on the source sequence) drives ``target`` (a spec handle)."""

    source: Union[Str, SourceHandle]
    target: Str


class MixingSpec(_Section):
    """Deformation mixing (§4.3): the target's handles follow the source's aligned handle trajectories.

    ``source`` is the source sequence file (any format meshseq reads), or
    ``dataset:NAME`` for a built-in.  ``align``: ``similarity`` (scale,
    rotation, translation per pair, Umeyama), ``rigid``, ``rest`` (the source's
    motion since its frame 0 applied from the target's frame 0: for a source doing another
    kind of motion) or ``none``.  Sequences
    of different lengths are resampled in time to the target's frames.
    """

    source: Str
    pairs: list[MixPair] = Field(..., min_length=1)
    align: Literal["similarity", "rigid", "rest", "none"] = "similarity"
    rotations: Bool = True
    source_frames: Optional[Str] = Field(None, description="'a:b' slice of the source")
    hold: list[Str] = Field(default_factory=list, description="target handles held where the target has them (a flag's pole)")


class FilterSpec(_Section):
    """Deformation filtering (§4.4) on handle trajectories in their parents' frames.

    ``kind``: ``cartoon`` (``X − strength · X ⊗ LoG_sigma``, Wang et al. 2006) or
    ``gaussian`` (``(1 − strength) X + strength · X ⊗ G_sigma``).  ``sigma`` is
    in frames.  ``handles`` to filter (default: every spec handle);
    ``parents`` maps a handle to its parent handle (default: the root, the
    mesh centroid).  ``feet``: foot handles whose footprints are never
    filtered (blended back over ``blend_frames``).  ``keep_spread``: keep each frame's
    spread of the handles (their RMS distance from their common centroid) at the input's;
    default (None): on for ``gaussian``, off for ``cartoon``.
    """

    kind: Literal["cartoon", "gaussian"] = "cartoon"
    keep_spread: Optional[Bool] = None
    sigma: Num = Field(3.0, gt=0, le=100_000)
    strength: Num = Field(1.0, ge=0, le=100)
    handles: Optional[list[Str]] = None
    parents: dict[str, Str] = Field(default_factory=dict)
    filter_root: Bool = True
    filter_rotations: Bool = True
    feet: list[Str] = Field(default_factory=list)
    detect: DetectSpec = Field(default_factory=DetectSpec)
    blend_frames: Int = Field(3, ge=0, le=1_000_000)

    @model_validator(mode="after")
    def _no_self_parent(self):
        for k, v in self.parents.items():
            if k == v:
                raise ValueError(f"parents: handle {k!r} cannot be its own parent")
        return self


class MorphConstraint(_Section):
    """Keep ``handle`` planted (at its mean blended position) over output frames ``frames`` = [a, b] inclusive."""

    handle: Str
    frames: tuple[Int, Int]

    @field_validator("frames")
    @classmethod
    def _order(cls, v):
        if v[0] < 0 or v[1] < v[0]:
            raise ValueError(f"expected [a, b] with 0 <= a <= b, got {list(v)}")
        return v


class MorphSpec(_Section):
    """Spacetime morphing (§4.5) of the input (source) into ``target`` (a sequence file or ``dataset:NAME``).

    ``source_interval`` / ``target_interval``: inclusive frame ranges [a, b]
    (lengths may differ).  The output is the source before its interval,
    ``frames`` blended frames (default: the mean of the two interval lengths),
    then the aligned target after its interval.  ``align``: ``rigid`` (best
    rigid transform of target frame a_t onto source frame a_s), ``none``, or a
    4×4 matrix (row-major list of 4 rows).  ``correspondence``: optional file
    (.npy or text) with, per source vertex, the target vertex index.
    ``feet``: handles whose detected footprints in the blend stay planted;
    ``constraints``: explicit planted handle intervals in output frames.
    ``surface_map``: a map file from ``meshseq correspond`` (a target of other connectivity is
    resampled on the source's); ``time_pairs``: matched [source frame, target frame] pairs inside the
    intervals (default: a uniform time warp); ``blend``: the blend schedule, ``linear`` or ``smoothstep``.
    """

    target: Str
    source_interval: tuple[Int, Int]
    target_interval: tuple[Int, Int]
    frames: Optional[Int] = Field(None, ge=2, le=10_000_000)
    align: Union[Literal["rigid", "none"], list[list[Num]]] = "rigid"
    correspondence: Optional[Str] = None
    feet: list[Str] = Field(default_factory=list)
    detect: DetectSpec = Field(default_factory=DetectSpec)
    constraints: list[MorphConstraint] = Field(default_factory=list)
    laplacian: Literal["uniform", "cotan"] = "uniform"
    surface_map: Optional[str] = None
    time_pairs: list[tuple[int, int]] = Field(default_factory=list)
    blend: Literal["linear", "smoothstep"] = "linear"

    @field_validator("source_interval", "target_interval")
    @classmethod
    def _interval(cls, v):
        if v[0] < 0 or v[1] <= v[0]:
            raise ValueError(f"expected [a, b] with 0 <= a < b, got {list(v)}")
        return v

    @field_validator("align")
    @classmethod
    def _matrix(cls, v):
        if isinstance(v, list):
            if len(v) != 4 or any(len(r) != 4 for r in v):
                raise ValueError("expected 'rigid', 'none' or a 4x4 matrix (4 rows of 4 numbers)")
        return v
