"""Decodes a replay scene (framed [u32 LE length][msgpack] meshcat commands) with u-msgpack,
the decoder meshcat-python uses, and prints what it holds as JSON: every command's type and
path, every set_transform matrix, every object's geometry type and vertex count, every animation clip's tracks, key count
and duration (last key time / fps, as three.js computes it), and the set_animation options.
"""

import json
import struct
import sys

import umsgpack


def unframe(data):
    out, pos = [], 0
    while pos < len(data):
        if pos + 4 > len(data):
            raise SystemExit("truncated frame header")
        (n,) = struct.unpack_from("<I", data, pos)
        if pos + 4 + n > len(data):
            raise SystemExit("truncated frame")
        out.append(data[pos + 4 : pos + 4 + n])
        pos += 4 + n
    return out


def vertex_count(geometry):
    if geometry["type"] == "BufferGeometry":
        pos = geometry["data"]["attributes"]["position"]
        assert isinstance(pos["array"], umsgpack.Ext) and pos["array"].type == 0x17
        return len(pos["array"].data) // (4 * pos["itemSize"])
    if geometry["type"] == "_meshfile_geometry" and geometry["format"] == "stl":
        data = geometry["data"].data
        (triangles,) = struct.unpack_from("<I", data, 80)
        return 3 * triangles
    return None


def main():
    frames = unframe(open(sys.argv[1], "rb").read())
    commands, objects, clips, options, transforms = [], [], [], None, {}
    for raw in frames:
        cmd = umsgpack.unpackb(raw)
        commands.append({"type": cmd["type"], "path": cmd.get("path")})
        if cmd["type"] == "set_transform":
            transforms[cmd["path"]] = cmd["matrix"]
        if cmd["type"] == "set_object":
            obj = cmd["object"]
            objects.append({
                "path": cmd["path"],
                "type": obj["object"]["type"],
                "geometry": obj["geometries"][0]["type"],
                "vertices": vertex_count(obj["geometries"][0]),
                "matrix": obj["object"]["matrix"],
                "material": obj["materials"][0]["type"],
            })
        if cmd["type"] == "set_animation":
            options = cmd["options"]
            for a in cmd["animations"]:
                clip = a["clip"]
                tracks = {t["name"]: t for t in clip["tracks"]}
                clips.append({
                    "path": a["path"],
                    "fps": clip["fps"],
                    "tracks": list(tracks),
                    "keys": len(clip["tracks"][0]["keys"]),
                    "duration_s": max(k["time"] for t in clip["tracks"] for k in t["keys"]) / clip["fps"],
                    "first": {n: t["keys"][0]["value"] for n, t in tracks.items()},
                    "last": {n: t["keys"][-1]["value"] for n, t in tracks.items()},
                })
    print(json.dumps({"commands": commands, "objects": objects, "clips": clips, "options": options,
                      "transforms": transforms,
                      "bytes": sum(len(f) + 4 for f in frames)}))


if __name__ == "__main__":
    main()
