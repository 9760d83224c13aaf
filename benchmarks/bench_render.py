"""Render: a 160-frame sequence of about 10k triangles to MP4 (target: well under 30 s).

The renderer builds one plotter and moves the points of its meshes in place
frame after frame (:class:`meshseq.render.Renderer`).  The peer, measured in the
same run, rebuilds a plotter for every frame (the naive way), timed on a few
frames and scaled to 160.  Also the crane (20k triangles, 175 frames) where
../shared/data is present.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import DATA, machine, write_section  # noqa: E402

SIZE = (640, 480)
NAIVE_FRAMES = 10


def _timed_video(seq, out) -> tuple[float, float]:
    from meshseq.render import save_video

    t0, c0 = time.perf_counter(), time.process_time()
    save_video(seq, out, size=SIZE)
    return time.perf_counter() - t0, time.process_time() - c0


def _naive_per_frame(seq) -> float:
    from meshseq.render import Renderer

    t0 = time.perf_counter()
    for k in range(NAIVE_FRAMES):
        with Renderer(seq, size=SIZE) as r:
            r.render(k)
    return (time.perf_counter() - t0) / NAIVE_FRAMES


def main() -> None:
    from meshseq import datasets, load

    cases = [("walker (built-in, 160 frames)", datasets.load("walker", frames=160))]
    pc2 = DATA / "crane" / "crane.pc2"
    if pc2.exists():
        cases.append(("crane (Vlasic et al. 2008, 175 frames)", load(pc2)))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, seq in cases:
            wall, cpu = _timed_video(seq, Path(tmp) / "v.mp4")
            naive = _naive_per_frame(seq) * seq.n_frames
            rows.append(f"| {label} | {seq.n_faces} | {wall:.1f} s ({1000 * wall / seq.n_frames:.0f} ms/frame) "
                        f"| {cpu:.1f} s | {naive:.1f} s | {naive / wall:.1f}x |")
            print(rows[-1], flush=True)
    md = "\n".join([
        "## render: sequence to MP4",
        "",
        f"{machine()}. Panel {SIZE[0]}x{SIZE[1]}, H.264 through imageio-ffmpeg, offscreen EGL (software Mesa).",
        "Peer: a new plotter per frame (timed on "
        f"{NAIVE_FRAMES} frames, scaled). Wall time depends on the load of this shared machine;",
        "CPU time is of this process (all threads).",
        "",
        "| sequence | triangles | one plotter, points in place (wall) | CPU | plotter per frame (wall) | speed-up |",
        "|---|---|---|---|---|---|",
        *rows,
    ])
    write_section("render", md)


if __name__ == "__main__":
    main()
