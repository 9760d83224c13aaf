"""Advanced editing modes (paper §4): footprints, terrains, path editing, mixing, filtering, morphing."""
