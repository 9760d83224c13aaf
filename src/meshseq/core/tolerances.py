"""Named tolerances, collected in one place (relative to the bounding-box diagonal unless said)."""

#: two positions closer than this (relative to the diagonal) are the same
POSITION_RTOL = 1e-9
#: squared area below which a face counts as degenerate (relative to diagonal**2)
DEGENERATE_AREA_RTOL = 1e-14
#: a float32 file round trip is exact; OBJ round trips agree to the printed precision
OBJ_DIGITS = 9
