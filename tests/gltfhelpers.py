"""glTF checks shared by tests/io (test_io_scene, test_io_dcc): the Khronos rules on the file, the validator.

``from gltfhelpers import check_gltf_rules`` (``tests/`` is on ``sys.path``: ``pythonpath`` in pyproject.toml).
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest


def gltf_json_and_bin(path: Path):
    """(JSON document, binary buffer) of a .glb or a .gltf with an embedded buffer."""
    data = path.read_bytes()
    if data[:4] == b"glTF":
        magic, version, length = struct.unpack_from("<4sII", data)
        assert version == 2 and length == len(data) and length % 4 == 0
        jlen, jtype = struct.unpack_from("<II", data, 12)
        assert jtype == 0x4E4F534A and jlen % 4 == 0
        doc = json.loads(data[20 : 20 + jlen])
        blen, btype = struct.unpack_from("<II", data, 20 + jlen)
        assert btype == 0x004E4942 and blen % 4 == 0
        return doc, data[28 + jlen : 28 + jlen + blen]
    doc = json.loads(data)
    uri = doc["buffers"][0]["uri"]
    assert uri.startswith("data:application/octet-stream;base64,")
    return doc, base64.b64decode(uri.split(",", 1)[1])


def check_gltf_rules(path: Path) -> dict:
    """The Khronos validator's rules that our writer must meet, checked on the file itself."""
    doc, blob = gltf_json_and_bin(path)
    assert doc["asset"]["version"] == "2.0"
    size = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
    ncomp = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
    views, accs = doc["bufferViews"], doc["accessors"]
    assert doc["buffers"][0]["byteLength"] <= len(blob)
    users: dict[int, int] = {}
    for v in views:
        assert v.get("byteOffset", 0) % 4 == 0
        assert v.get("byteOffset", 0) + v["byteLength"] <= doc["buffers"][0]["byteLength"]
    for i, a in enumerate(accs):
        v = views[a["bufferView"]]
        users[a["bufferView"]] = users.get(a["bufferView"], 0) + 1
        assert (v.get("byteOffset", 0) + a.get("byteOffset", 0)) % size[a["componentType"]] == 0
        assert a.get("byteOffset", 0) + a["count"] * size[a["componentType"]] * ncomp[a["type"]] <= v["byteLength"]
    mesh = doc["meshes"][0]
    prim = mesh["primitives"][0]
    pos_accessors = [prim["attributes"]["POSITION"]] + [t["POSITION"] for t in prim.get("targets", [])]
    for i in pos_accessors:
        a = accs[i]
        assert a["type"] == "VEC3" and a["componentType"] == 5126 and len(a["min"]) == 3 and len(a["max"]) == 3
        off = views[a["bufferView"]].get("byteOffset", 0) + a.get("byteOffset", 0)
        vals = np.frombuffer(blob, "<f4", count=3 * a["count"], offset=off).reshape(-1, 3)
        np.testing.assert_array_equal(vals.min(0), np.float32(a["min"]))
        np.testing.assert_array_equal(vals.max(0), np.float32(a["max"]))
        assert views[a["bufferView"]].get("target") == 34962
        # vertex bufferViews used by two accessors need a byteStride
        assert users[a["bufferView"]] == 1 or "byteStride" in views[a["bufferView"]]
    assert views[accs[prim["indices"]]["bufferView"]].get("target") == 34963
    targets = prim.get("targets", [])
    if targets:
        assert len(mesh["weights"]) == len(targets)
        assert len(mesh["extras"]["targetNames"]) == len(targets)
        (anim,) = doc["animations"]
        smp = anim["samplers"][anim["channels"][0]["sampler"]]
        assert anim["channels"][0]["target"]["path"] == "weights" and smp["interpolation"] == "STEP"
        a_in = accs[smp["input"]]
        assert "min" in a_in and "max" in a_in
        off = views[a_in["bufferView"]].get("byteOffset", 0) + a_in.get("byteOffset", 0)
        t = np.frombuffer(blob, "<f4", count=a_in["count"], offset=off)
        assert np.all(np.diff(t) > 0) and t[0] == np.float32(a_in["min"][0]) and t[-1] == np.float32(a_in["max"][0])
        assert accs[smp["output"]]["count"] == a_in["count"] * len(targets)
        # frame k shows target k with weight 1
        a_out = accs[smp["output"]]
        off = views[a_out["bufferView"]].get("byteOffset", 0) + a_out.get("byteOffset", 0)
        W = np.frombuffer(blob, "<f4", count=a_out["count"], offset=off).reshape(a_in["count"], len(targets))
        np.testing.assert_array_equal(W, np.eye(len(targets)))
    return doc


def validator_dir() -> Path:
    """The npm gltf-validator package: installed once into a cache folder; skip without node/npm or network."""
    if shutil.which("node") is None or shutil.which("npm") is None:
        pytest.skip("node/npm not available for the Khronos glTF validator")
    root = Path(os.environ.get("MESHSEQ_GLTF_VALIDATOR_DIR", Path.home() / ".cache" / "meshseq-tests" / "gltf-validator"))
    pkg = root / "node_modules" / "gltf-validator"
    if not pkg.is_dir():
        root.mkdir(parents=True, exist_ok=True)
        try:
            subprocess.run(
                ["npm", "install", "--no-audit", "--no-fund", "--prefix", str(root), "gltf-validator@2.0.0-dev.3.10"],
                check=True, capture_output=True, timeout=120,
            )  # fmt: skip
        except (subprocess.SubprocessError, OSError) as e:
            pytest.skip(f"could not install gltf-validator from npm ({type(e).__name__})")
    if not pkg.is_dir():
        pytest.skip("gltf-validator package not available")
    return pkg


#: node script: validate the file argv[3] with the package argv[2], print its issues as JSON
VALIDATE_JS = """
const fs = require('fs');
const v = require(process.argv[2]);
const f = process.argv[3];
v.validateBytes(new Uint8Array(fs.readFileSync(f)), {uri: f, maxIssues: 100})
  .then(r => { console.log(JSON.stringify(r.issues)); })
  .catch(e => { console.error(String(e)); process.exit(3); });
"""
