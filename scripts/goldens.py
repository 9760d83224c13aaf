"""Golden outputs of every example spec and the demo, to prove a restructuring changed no result.

    python scripts/goldens.py record [--out DIR]   # run every case, write DIR/goldens.json (+ arrays)
    python scripts/goldens.py check  [--out DIR]   # run again, compare with DIR/goldens.json

Each case runs through the command line (``meshseq edit`` / ``deform`` / ``correspond`` / the demo),
exactly as the example's header comment says, in a scratch folder laid out like the repository
root.  A case's fingerprint is the SHA-256 of its output positions as little-endian float64 (and,
for a mesh, its faces).  ``check`` reports, for each case, ``identical`` or the largest absolute
difference against the recorded arrays, so a last-bit change can be told from a real one.
Real-data cases are skipped with a message when ../shared/data is absent.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("MESHSEQ_DATA", ROOT.parent / "shared" / "data")).resolve()
MESHSEQ = [sys.executable, "-m", "meshseq"]

# (name, preparation commands, the command whose output is golden, output file, needs data)
WALKER = [["example", "walker", "-o", "out/walker.npz"]]
CASES = []
for spec in sorted((ROOT / "examples" / "advanced").glob("*.toml")):
    prep = list(WALKER)
    if spec.stem == "morph":
        prep = prep + [["@python", "examples/advanced/make_morph_target.py"]]
    if spec.stem == "footprints_stairs":
        prep = [["example", "walker", "-o", "out/walker60.npz", "--frames", "60"]]
    CASES.append((f"advanced/{spec.stem}", prep,
                  ["edit", "out/walker60.npz" if spec.stem == "footprints_stairs" else "out/walker.npz", f"examples/advanced/{spec.name}", "-o", "OUT"], "npz", False))
CASES += [
    ("walker_leg", WALKER, ["edit", "out/walker.npz", "examples/walker_leg.toml", "-o", "OUT"], "npz", False),
    ("twist_bar", [["example", "twist_bar", "-o", "out/bar.npz"]],
     ["edit", "out/bar.npz", "examples/twist_bar.toml", "-o", "OUT"], "npz", False),
    ("horse_gallop", [], ["edit", "DATA/horse_gallop/obj", "examples/horse_gallop.toml", "-o", "OUT"], "npz", True),
    ("crane", [], ["edit", "DATA/crane/crane.pc2", "examples/crane.json", "--faces", "DATA/crane/crane.obj", "-o", "OUT"], "npz", True),
    ("quality/crane_hand_raise", [],
     ["edit", "DATA/crane/crane.pc2", "examples/quality/crane_hand_raise.json", "--faces",
      "DATA/crane/crane.obj", "-o", "OUT"], "npz", True),
    ("quality/horse_head_hoof", [],
     ["edit", "DATA/horse_gallop/obj", "examples/quality/horse_head_hoof.toml", "-o", "OUT"], "npz", True),
    ("quality/cow_head", [],
     ["edit", "DATA/elastic_cow/elastic_cow.mdd", "examples/quality/cow_head.toml", "--faces",
      "DATA/elastic_cow/elastic_cow.obj", "-o", "OUT"], "npz", True),
    ("quality/elephant_head", [],
     ["edit", "DATA/elephant_gallop/elephant_gallop.npz", "examples/quality/elephant_head.toml", "-o", "OUT"],
     "npz", True),
    ("armadillo_deform", [],
     ["deform", "DATA/static/armadillo.obj", "examples/armadillo_deform.toml", "-o", "OUT"], "obj", True),
    ("morph/horse_elephant", [
        ["correspond", "DATA/horse_gallop/obj", "DATA/elephant_gallop/elephant_gallop.npz", "--markers",
         "examples/morph/horse_elephant_markers.toml", "-o", "out/horse_elephant_map.npz"]],
     ["edit", "DATA/horse_gallop/obj", "examples/morph/horse_elephant.toml", "-o", "OUT"], "npz", True),
    ("demo", [], ["@demo"], "npz", False),
]


def _arrays(path: Path) -> dict[str, np.ndarray]:
    sys.path.insert(0, str(ROOT / "src"))
    from meshseq import load

    seq = load(path)
    return {"positions": np.asarray(seq.vertices, "<f8"), "faces": np.asarray(seq.faces, "<i8")}


def _digest(arrs: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for k in sorted(arrs):
        h.update(k.encode())
        h.update(np.ascontiguousarray(arrs[k]).tobytes())
    return h.hexdigest()


def _run(args: list[str], cwd: Path, out: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    if args[0] == "@demo":
        cmd = [sys.executable, "-m", "meshseq.demo", "--out", str(out.parent / "demo")]
    elif args[0] == "@python":
        cmd = [sys.executable, *args[1:]]
    else:
        cmd = MESHSEQ + ["-q"] + [str(out) if a == "OUT" else a.replace("DATA", str(DATA)) for a in args]
        cmd.append("--force")
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {r.returncode}: {r.stderr.strip()[-800:]}")


def run_all(store: Path, only: list[str] | None) -> dict[str, dict]:
    results: dict[str, dict] = {}
    # beside the checkout, so a spec's relative "../../../shared/data" resolves as it does from the root
    with tempfile.TemporaryDirectory(dir=ROOT.parent, prefix=".goldens-") as tmp:
        work = Path(tmp)
        shutil.copytree(ROOT / "examples", work / "examples")
        (work / "out").mkdir()
        for name, prep, cmd, ext, needs_data in CASES:
            if only and name not in only:
                continue
            if needs_data and not DATA.is_dir():
                print(f"skip {name}: {DATA} is absent", flush=True)
                continue
            t0 = time.perf_counter()
            out = work / "out" / (name.replace("/", "__") + "." + ext)
            for p in prep:
                _run(p, work, out)
            _run(cmd, work, out)
            if cmd[0] == "@demo":
                out = work / "out" / "demo" / "walker_fig1.npz"
            arrs = _arrays(out)
            np.savez(store / (name.replace("/", "__") + ".npz"), **arrs)
            results[name] = {"sha256": _digest(arrs), "shape": list(arrs["positions"].shape),
                             "seconds": round(time.perf_counter() - t0, 1)}
            print(f"{name:32s} {results[name]['sha256'][:16]}  {results[name]['seconds']} s", flush=True)
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=["record", "check"])
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "goldens")
    ap.add_argument("--only", nargs="*", help="case names to run (default: all)")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    if a.mode == "record":
        res = run_all(a.out, a.only)
        book = a.out / "goldens.json"
        old = json.loads(book.read_text()) if book.exists() else {}
        old.update(res)
        book.write_text(json.dumps(old, indent=1, sort_keys=True) + "\n")
        print(f"recorded {len(res)} cases in {book}")
        return 0
    ref = json.loads((a.out / "goldens.json").read_text())
    keep = {k: np.load(a.out / (k.replace("/", "__") + ".npz")) for k in ref}
    check = a.out / "check"
    check.mkdir(exist_ok=True)
    res = run_all(check, a.only)
    bad = 0
    for name, r in res.items():
        if name not in ref:
            print(f"{name}: no golden recorded")
            continue
        if r["sha256"] == ref[name]["sha256"]:
            print(f"{name:32s} identical")
            continue
        new = np.load(check / (name.replace("/", "__") + ".npz"))
        old = keep[name]
        if old["positions"].shape != new["positions"].shape:
            print(f"{name:32s} DIFFERENT shape {old['positions'].shape} -> {new['positions'].shape}")
        else:
            d = float(np.abs(old["positions"] - new["positions"]).max())
            print(f"{name:32s} DIFFERENT max |dx| = {d:.3e}")
        bad += 1
    print(f"{len(res) - bad} identical, {bad} different")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
