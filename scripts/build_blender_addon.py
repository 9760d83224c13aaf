"""Build the Blender extension zip of ``blender/meshseq_blender`` (``make blender-addon``).

The zip holds the add-on's files at its root, with ``blender_manifest.toml``, as Blender's
*Install from Disk* expects.  Usage: ``python scripts/build_blender_addon.py [OUT_DIR]`` (default ``dist``).
"""

from __future__ import annotations

import re
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "blender" / "meshseq_blender"


def build(out_dir: Path) -> Path:
    manifest = (SRC / "blender_manifest.toml").read_text()
    version = re.search(r'^version\s*=\s*"([^"]+)"', manifest, re.M).group(1)
    out_dir.mkdir(parents=True, exist_ok=True)
    out = out_dir / f"meshseq_blender-{version}.zip"
    tmp = out.with_suffix(".zip.partial")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for f in sorted(SRC.rglob("*")):
            if f.is_file() and "__pycache__" not in f.parts and f.suffix != ".pyc":
                z.write(f, f.relative_to(SRC).as_posix())
    tmp.replace(out)
    return out


if __name__ == "__main__":
    print(build(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "dist"))
