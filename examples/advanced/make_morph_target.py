"""Write the morph example's target: a heavier walker (same connectivity) with a higher step.

    python examples/advanced/make_morph_target.py [--frames 60] [--resolution 1.0] [--out out/advanced]

The shape change is a smooth bulge of the torso (its cross-section scaled by up
to 35 % about the body's centre line, fading out towards the legs, head and
tail); the gait has a higher lift and a longer stride.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from meshseq import datasets, save


def heavy_walker(frames: int = 60, resolution: float = 1.0):
    """The built-in walker with a bulging torso and a higher, longer step (same faces, same groups)."""
    seq = datasets.load("walker", frames=frames, resolution=resolution, lift=0.22, stride=1.0)
    V0 = seq.vertices[0]
    x0 = 0.5 * (V0[:, 0].min() + V0[:, 0].max())
    t = np.clip((V0[:, 1] - 0.7) / 0.4, 0.0, 1.0)
    w = np.exp(-((V0[:, 0] - x0) / 0.9) ** 2) * t * t * (3 - 2 * t)  # torso only, fading into the legs
    out = seq.vertices.copy()
    for k in range(seq.n_frames):
        V = out[k]
        cy = np.average(V[:, 1], weights=w + 1e-12)
        cz = np.average(V[:, 2], weights=w + 1e-12)
        off = np.c_[np.zeros(len(V)), V[:, 1] - cy, V[:, 2] - cz]
        out[k] = V + 0.35 * w[:, None] * off
    return seq.replace(vertices=out, name="walker_heavy")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--resolution", type=float, default=1.0)
    ap.add_argument("--out", default="out/advanced")
    a = ap.parse_args(argv)
    Path(a.out).mkdir(parents=True, exist_ok=True)
    p = Path(a.out) / "walker_heavy.npz"
    save(heavy_walker(a.frames, a.resolution), p)
    print(f"wrote {p}")


if __name__ == "__main__":
    main()
