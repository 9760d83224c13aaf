"""Correspondence and morph, horse_gallop -> elephant_gallop (../shared/data; skipped without it).

Ours: ``correspond`` (marker-guided registration, then projection) with the example marker file, and
the 48-frame spacetime morph through the map.  Peers, measured in the same run, are what one writes
first: for the map, a similarity fit on the markers (Umeyama) and then each horse vertex's closest
point on the elephant (libigl AABB); for the morph, the linear blend of positions.  Quality is
measured the same way for both (libigl distances; folds against the target normals; mean second
difference over the inputs').  One run each: the machine is shared and loaded, so the wall times
are inflated; CPU time is this process's.  ``--all-frames`` adds the opt-in row untangled in every frame
(one more correspondence).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import DATA, ROOT, machine, write_section  # noqa: E402


def _timed(fn):
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t0, time.process_time() - c0


def _quality(P, F, E, Ft, frames):
    import igl

    from meshseq.correspond import count_folds

    worst_mean, worst_max = 0.0, 0.0
    for k in frames:
        Vt = E.vertices[k]
        Q = np.concatenate([P[k], P[k][F].mean(1)])
        d = np.sqrt(igl.point_mesh_squared_distance(Q, Vt, Ft)[0]) / float(np.linalg.norm(np.ptp(Vt, 0)))
        worst_mean, worst_max = max(worst_mean, d.mean()), max(worst_max, d.max())
    folds = []
    for k in (0, *frames):
        _, face, _ = igl.point_mesh_squared_distance(P[k], E.vertices[k], Ft)
        folds.append(count_folds(P[k], F, E.vertices[k], Ft, np.asarray(face).ravel()))
    return worst_mean, worst_max, folds[0], max(folds)


def _against_both(M, A, B, F):
    """Most triangles, over the frames, facing against both inputs at that frame."""
    from meshseq.geometry import face_normals

    worst = 0
    for m, a, b in zip(M, A, B):
        n = face_normals(m, F, unit=False)
        worst = max(worst, int(np.sum((np.einsum("ij,ij->i", n, face_normals(a, F, unit=False)) <= 0)
                                      & (np.einsum("ij,ij->i", n, face_normals(b, F, unit=False)) <= 0))))
    return worst


def _jitter(Vs):
    return float(np.linalg.norm(Vs[2:] - 2 * Vs[1:-1] + Vs[:-2], axis=2).mean())


def main() -> None:
    import igl

    from meshseq import load
    from meshseq.advanced.morphing import blend_weights, morph
    from meshseq.advanced.transforms import similarity_fit
    from meshseq.correspond import SurfaceMap, correspond, read_markers, resample

    h_path, e_path = DATA / "horse_gallop" / "obj", DATA / "elephant_gallop" / "elephant_gallop.npz"
    if not (h_path.exists() and e_path.exists()):
        print(f"skipped: {h_path} or {e_path} not found")
        return
    H, E = load(h_path), load(e_path)
    markers = read_markers(ROOT / "examples" / "morph" / "horse_elephant_markers.toml")
    load_avg = os.getloadavg()[0]
    smap, wall, cpu = _timed(lambda: correspond(H, E, markers))
    # the opt-in row costs a correspondence (minutes on a loaded machine): on request (--all-frames)
    every = _timed(lambda: correspond(H, E, markers, all_frames=True)) if "--all-frames" in sys.argv else None
    bare, b_wall, b_cpu = _timed(lambda: correspond(H, E, markers, repair="none"))

    def naive():
        s, R, t = similarity_fit(H.vertices[0][markers.source], E.vertices[0][markers.target])
        _, f, _ = igl.point_mesh_squared_distance(s * H.vertices[0] @ R.T + t, E.vertices[0], E.faces)
        from meshseq.correspond.closest import point_triangle

        X = s * H.vertices[0] @ R.T + t
        f = np.asarray(f).ravel()
        _, W = point_triangle(X, *(E.vertices[0][E.faces[f, i]] for i in range(3)))
        return SurfaceMap(E.faces[f], W, H.faces, E.n_vertices)

    peer, p_wall, p_cpu = _timed(naive)
    frames = range(0, 48, 6)
    rows = []
    cases = [("ours: registration + projection + smoothing + surface untangling and its restart (default)", smap, wall, cpu)]
    if every is not None:
        cases.append(("ours, also untangled in every other frame (all_frames=True, `--all-frames`)", *every))
    cases += [("ours without fold repair (repair='none')", bare, b_wall, b_cpu),
              ("peer: similarity on the markers + closest point", peer, p_wall, p_cpu)]
    for label, m, w, c in cases:
        P = m.apply(E.vertices)
        mean, mx, folds, folds_any = _quality(P, H.faces, E, E.faces, frames)
        err = np.linalg.norm(P[0][markers.source] - E.vertices[0][markers.target], axis=1).max() / E.diagonal
        rows.append(f"| {label} | {w:.1f} s | {c:.1f} s | {100 * mean:.3f} % | {100 * mx:.1f} % | {folds} | {folds_any} | {100 * err:.2g} % |")
        print(rows[-1], flush=True)
    # the default map over all 48 frames (the rows above: 8 of them)
    mean48, max48, _, folds48 = _quality(smap.apply(E.vertices), H.faces, E, E.faces, range(48))
    all48 = (f"Over all 48 frames the default map has at most {folds48} folds in a frame, surface distance max "
             f"{100 * max48:.2f} %, mean {100 * mean48:.3f} % (worst frame).")
    print(all48)
    R = resample(E, smap)
    (out, _), m_wall, m_cpu = _timed(lambda: morph(H, E, (0, 47), (0, 47), frames=48, align="none", surface_map=smap))
    t = blend_weights(48)[:, None, None]
    lin, l_wall, l_cpu = _timed(lambda: (1 - t) * H.vertices + t * R.vertices)
    ref = 0.5 * (_jitter(H.vertices) + _jitter(R.vertices))
    mrows = [f"| ours: local frames + Laplacian coordinates | {m_wall:.2f} s | {m_cpu:.2f} s | {_jitter(out.vertices) / ref:.2f} "
             f"| {_against_both(out.vertices, H.vertices, R.vertices, H.faces)} |",
             f"| peer: linear blend of positions | {l_wall:.3f} s | {l_cpu:.3f} s | {_jitter(lin) / ref:.2f} "
             f"| {_against_both(lin, H.vertices, R.vertices, H.faces)} |"]
    print(*mrows, sep="\n")
    md = "\n".join([
        "## correspond: horse_gallop → elephant_gallop (8,431 onto 42,321 vertices)",
        "",
        f"{machine()}; load average {load_avg:.1f} at the start, {os.getloadavg()[0]:.1f} at the end (a shared machine: "
        "wall times inflated).",
        f"The default's parts (wall): registration {smap.report['registration_seconds']:.1f} s, smoothing "
        f"{smap.report['untangle_seconds']:.1f} s, surface untangling with its restart "
        f"{(smap.report['surface_untangle'] or {}).get('seconds', 0.0):.1f} s.",
        f"{len(markers.names)} markers (examples/morph/horse_elephant_markers.toml). Distances: the remeshed surface (vertices and",
        "triangle centres) to the true elephant, worst of 8 frames, relative to the diagonal; folds at frame 0 and the",
        "worst of the 8 frames (0, 6, ..., 42).",
        "",
        "| map | wall | CPU | surface distance, mean | max | folds at frame 0 (of 16,843) | worst of the 8 frames | marker error |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        all48,
        "",
        "48-frame morph through the (default) map (jitter: mean second difference over the mean of the two inputs';",
        "turned: the most triangles, over the frames, facing against both the horse and the remeshed elephant there):",
        "",
        "| morph | wall | CPU | jitter ratio | turned triangles |",
        "|---|---|---|---|---|",
        *mrows,
    ])
    write_section("correspond", md)


if __name__ == "__main__":
    main()
