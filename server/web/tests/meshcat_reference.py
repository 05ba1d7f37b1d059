"""Cross-check of our meshcat command encoder against meshcat-python 0.3.2.

Input (argv[1]): a JSON file {"frames": "<path of our framed commands>", "cases": [...]}, one
case per command, describing the same command in plain data. This script builds each command
with meshcat-python's own classes (same uuids), packs it with u-msgpack (what meshcat-python
sends), decodes both byte strings with u-msgpack and compares them structurally: same keys,
same types of container, equal strings/ints/bools, floats within 1e-6 relative (our animation
keys are 32-bit, as three.js stores them), typed arrays (msgpack extensions) byte for byte.
Prints {"results": [{"case": i, "kind": ..., "equal": bool, "diff": str}]} on stdout.
"""

import base64
import io
import json
import struct
import sys

import numpy as np
import umsgpack

import meshcat.geometry as g
from meshcat import commands as c
from meshcat.animation import Animation, AnimationClip, js_position, js_quaternion
from meshcat.path import Path


def path_of(text):
    return Path(tuple(p for p in text.split("/") if p))


def with_uuids(obj, uuids):
    obj.uuid = uuids["object"]
    obj.geometry.uuid = uuids["geometry"]
    obj.material.uuid = uuids["material"]
    return obj


def material(case):
    cls = {
        "MeshPhongMaterial": g.MeshPhongMaterial,
        "MeshBasicMaterial": g.MeshBasicMaterial,
        "LineBasicMaterial": g.LineBasicMaterial,
    }[case["material"]]
    return cls(color=case["color"], opacity=case["opacity"], linewidth=case["linewidth"])


def matrix4(row_major):
    return np.array(row_major, dtype=float).reshape(4, 4)


def build(case):
    kind = case["kind"]
    if kind == "mesh":
        geom = g.TriangularMeshGeometry(np.array(case["vertices"]), np.array(case["faces"]))
        obj = with_uuids(g.Mesh(geom, material(case)), case["uuids"])
        return c.SetObject(obj, path=path_of(case["path"]))
    if kind == "stl":
        geom = g.StlMeshGeometry.from_stream(io.BytesIO(base64.b64decode(case["stl_b64"])))
        obj = with_uuids(g.Mesh(geom, material(case)), case["uuids"])
        return c.SetObject(obj, path=path_of(case["path"]))
    if kind == "line":
        geom = g.PointsGeometry(np.array(case["points"], dtype=np.float32).T)
        obj = with_uuids(g.Line(geom, material(case)), case["uuids"])
        return c.SetObject(obj, path=path_of(case["path"]))
    if kind == "transform":
        return c.SetTransform(matrix4(case["matrix_row_major"]), path_of(case["path"]))
    if kind == "property":
        return c.SetProperty(case["property"], case["value"], path_of(case["path"]))
    if kind == "delete":
        return c.Delete(path_of(case["path"]))
    if kind == "animation":
        clips = {}
        for clip_case in case["clips"]:
            clip = AnimationClip(fps=clip_case["fps"])
            for key in clip_case["keys"]:
                m = matrix4(key["matrix_row_major"])
                clip.set_property(key["frame"], "position", "vector3", js_position(m))
                clip.set_property(key["frame"], "quaternion", "quaternion", js_quaternion(m))
                if "scale" in key:
                    clip.set_property(key["frame"], "scale", "vector3", key["scale"])
            clips[path_of(clip_case["path"])] = clip
        return c.SetAnimation(Animation(clips), play=case["play"], repetitions=case["repetitions"])
    raise ValueError("unknown case kind " + kind)


def normalise(value):
    # meshcat-python 0.3.2 still writes the deprecated mesh type name "_meshfile"; its viewer
    # renames it to "_meshfile_geometry" (with a console warning), which is what we send.
    if isinstance(value, dict):
        out = {k: normalise(v) for k, v in value.items()}
        if out.get("type") == "_meshfile":
            out["type"] = "_meshfile_geometry"
        return out
    if isinstance(value, list):
        return [normalise(v) for v in value]
    return value


def diff(ours, theirs, where="$"):
    if isinstance(theirs, umsgpack.Ext) or isinstance(ours, umsgpack.Ext):
        if not (isinstance(theirs, umsgpack.Ext) and isinstance(ours, umsgpack.Ext)):
            return f"{where}: extension vs {type(ours).__name__}/{type(theirs).__name__}"
        if ours.type != theirs.type:
            return f"{where}: ext type {ours.type:#x} vs {theirs.type:#x}"
        if ours.data != theirs.data:
            return f"{where}: ext payloads differ ({len(ours.data)} vs {len(theirs.data)} bytes)"
        return None
    if isinstance(theirs, dict):
        if not isinstance(ours, dict):
            return f"{where}: {type(ours).__name__} vs map"
        if set(ours) != set(theirs):
            return f"{where}: keys {sorted(ours)} vs {sorted(theirs)}"
        for k in theirs:
            d = diff(ours[k], theirs[k], f"{where}.{k}")
            if d:
                return d
        return None
    if isinstance(theirs, list):
        if not isinstance(ours, list) or len(ours) != len(theirs):
            return f"{where}: array of {len(ours) if isinstance(ours, list) else type(ours).__name__} vs {len(theirs)}"
        for i, (a, b) in enumerate(zip(ours, theirs)):
            d = diff(a, b, f"{where}[{i}]")
            if d:
                return d
        return None
    if isinstance(theirs, bool) or isinstance(ours, bool):
        return None if (type(ours) is bool and type(theirs) is bool and ours == theirs) else f"{where}: {ours!r} vs {theirs!r}"
    if isinstance(theirs, (int, float)) and isinstance(ours, (int, float)):
        if abs(ours - theirs) <= 1e-6 * max(1.0, abs(theirs)):
            return None
        return f"{where}: {ours!r} vs {theirs!r}"
    if type(ours) is not type(theirs) or ours != theirs:
        return f"{where}: {ours!r} vs {theirs!r}"
    return None


def unframe(data):
    out, pos = [], 0
    while pos < len(data):
        (n,) = struct.unpack_from("<I", data, pos)
        out.append(data[pos + 4 : pos + 4 + n])
        pos += 4 + n
    return out


def main():
    spec = json.load(open(sys.argv[1]))
    ours = unframe(open(spec["frames"], "rb").read())
    if len(ours) != len(spec["cases"]):
        raise SystemExit(f"{len(ours)} frames for {len(spec['cases'])} cases")
    results = []
    for i, (case, raw) in enumerate(zip(spec["cases"], ours)):
        theirs_bytes = umsgpack.packb(build(case).lower())
        mine = umsgpack.unpackb(raw)
        theirs = normalise(umsgpack.unpackb(theirs_bytes))
        d = diff(mine, theirs)
        results.append({"case": i, "kind": case["kind"], "equal": d is None, "diff": d or "",
                        "bytes_ours": len(raw), "bytes_theirs": len(theirs_bytes)})
    print(json.dumps({"results": results}))


if __name__ == "__main__":
    main()
