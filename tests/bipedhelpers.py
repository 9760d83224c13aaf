"""A tiny synthetic biped (a box whose two bottom halves walk along +X with planted feet), for tests/advanced.

``from bipedhelpers import make_biped`` (``tests/`` is on ``sys.path``: ``pythonpath`` in pyproject.toml).
"""

from __future__ import annotations

import numpy as np

from meshseq import MeshSequence
from meshseq.datasets.twist_bar import box_surface


def _smooth(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def make_biped(frames: int = 40, period: int = 20, stance: float = 0.6, speed: float = 0.02, lift: float = 0.08):
    """Box biped walking along +X; returns (seq, stance intervals {foot: [(a, b), ...]}).

    Feet: the bottom vertices on either side of the box's depth (groups foot_l, foot_r).
    Each foot is planted for ``stance`` of each ``period`` and swings forward by one
    stride (speed × period) with a lift; the right foot is half a period behind.
    """
    V, F = box_surface(3, 12, 4)
    V = V * 0.1  # 0.3 x 1.2 x 0.4
    T = frames
    stride = speed * period
    st = int(round(stance * period))

    def foot_track(shift):
        x = np.zeros(T)
        y = np.zeros(T)
        intervals = []
        for t in range(T):
            ph = t + shift
            cyc, r = divmod(ph, period)
            base = cyc * stride
            if r < st:
                x[t] = base
            else:
                s = (r - st + 1) / (period - st + 1)
                x[t] = base + stride * _smooth(s)
                y[t] = lift * np.sin(np.pi * s)
        # ground truth: frames where the foot does not move (landing frame included)
        t = 0
        while t < T:
            if y[t] == 0 and (t + 1 >= T or x[t + 1] == x[t] or (t > 0 and x[t - 1] == x[t])):
                a = t
                while t + 1 < T and x[t + 1] == x[a] and y[t + 1] == 0:
                    t += 1
                if t > a:
                    intervals.append((a, t))
            t += 1
        return x, y, intervals

    xl, yl, il = foot_track(0)
    xr, yr, ir = foot_track(period // 2)
    body = speed * np.arange(T) + stride / 2
    wf = 1 - _smooth(V[:, 1] / 0.45)
    side = _smooth((V[:, 2] - 0.1) / 0.2)  # 0 left, 1 right
    Vs = np.empty((T, len(V), 3))
    for t in range(T):
        fx = (1 - side) * xl[t] + side * xr[t]
        fy = (1 - side) * yl[t] + side * yr[t]
        dx = wf * fx + (1 - wf) * body[t]
        Vs[t] = V + np.c_[dx, wf * fy, np.zeros(len(V))]
    bottom = np.isclose(V[:, 1], 0)
    groups = {"foot_l": np.flatnonzero(bottom & (V[:, 2] < 0.15)), "foot_r": np.flatnonzero(bottom & (V[:, 2] > 0.25))}
    seq = MeshSequence(Vs, F, fps=24, name="biped", groups=groups)
    return seq, {"foot_l": il, "foot_r": ir}
