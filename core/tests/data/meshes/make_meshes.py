#!/usr/bin/env python3
"""Writes the binary mesh fixtures of core/tests/it/mesh_import.rs byte by byte with `struct`
(independently of gtpfa's own code). Run from this folder: `python3 make_meshes.py`.

- tetra_le.ply, tetra_be.ply: the unit tetrahedron (0,0,0) (1,0,0) (0,1,0) (0,0,1); binary
  little / big endian, double coordinates, an `int` list named `vertex_index`, an extra
  uchar colour per vertex and an extra `edge` element that must be skipped;
- points.ply: the same four points with no faces (a point cloud), binary little endian floats;
- cube.stl: the unit cube [0,1]^3 as binary STL (12 triangles, normals written as zero);
- two_boxes.glb: one box mesh (half extent 0.05) instanced by two nodes, `handle` at the
  origin and `head` translated by (0.2, 0, 0) and scaled by 2 along x;
- tetra.gltf + tetra.bin: the tetrahedron with an external buffer; tetra_embedded.gltf: the
  same with a base64 data URI.
"""
import base64
import json
import struct

TETRA_V = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
TETRA_F = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]


def ply_tetra(order):
    fmt = "little" if order == "<" else "big"
    head = (
        "ply\nformat binary_%s_endian 1.0\ncomment written by make_meshes.py\n"
        "element vertex 4\nproperty double x\nproperty double y\nproperty double z\n"
        "property uchar red\nelement face 4\nproperty list uchar int vertex_index\n"
        "element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n" % fmt
    ).encode()
    body = b""
    for v in TETRA_V:
        body += struct.pack(order + "dddB", *v, 200)
    for f in TETRA_F:
        body += struct.pack(order + "Biii", 3, *f)
    body += struct.pack(order + "ii", 0, 1)
    return head + body


def ply_points():
    head = (
        "ply\nformat binary_little_endian 1.0\nelement vertex 4\n"
        "property float x\nproperty float y\nproperty float z\nend_header\n"
    ).encode()
    return head + b"".join(struct.pack("<fff", *v) for v in TETRA_V)


def cube(lo, hi):
    """Vertex i has x = bit 0, y = bit 1, z = bit 2; faces wind counter-clockwise from outside."""
    v = [tuple(hi if (i >> k) & 1 else lo for k in range(3)) for i in range(8)]
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    tris = []
    for a, b, c, d in quads:
        tris += [(a, b, c), (a, c, d)]
    return v, tris


def stl_cube():
    v, tris = cube(0.0, 1.0)
    out = b"binary unit cube written by make_meshes.py".ljust(80, b" ")
    out += struct.pack("<I", len(tris))
    for t in tris:
        out += struct.pack("<3f", 0, 0, 0)
        for i in t:
            out += struct.pack("<3f", *v[i])
        out += struct.pack("<H", 0)
    return out


def pad(b, fill):
    return b + fill * ((4 - len(b) % 4) % 4)


def gltf_json(vertices, tris, uri, nodes, mesh_name):
    pos = b"".join(struct.pack("<3f", *p) for p in vertices)
    idx = b"".join(struct.pack("<3H", *t) for t in tris)
    data = pos + idx
    lo = [min(p[k] for p in vertices) for k in range(3)]
    hi = [max(p[k] for p in vertices) for k in range(3)]
    buffer = {"byteLength": len(data)}
    if uri is not None:
        buffer["uri"] = uri
    doc = {
        "asset": {"version": "2.0", "generator": "make_meshes.py"},
        "scene": 0,
        "scenes": [{"nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": [{"name": mesh_name, "primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [buffer],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": len(pos), "target": 34962},
            {"buffer": 0, "byteOffset": len(pos), "byteLength": len(idx), "target": 34963},
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": len(vertices), "type": "VEC3", "min": lo, "max": hi},
            {"bufferView": 1, "componentType": 5123, "count": 3 * len(tris), "type": "SCALAR"},
        ],
    }
    return doc, data


def glb(doc, data):
    js = pad(json.dumps(doc).encode(), b" ")
    bin_ = pad(data, b"\0")
    total = 12 + 8 + len(js) + 8 + len(bin_)
    out = struct.pack("<4sII", b"glTF", 2, total)
    out += struct.pack("<I4s", len(js), b"JSON") + js
    out += struct.pack("<I4s", len(bin_), b"BIN\0") + bin_
    return out


def main():
    open("tetra_le.ply", "wb").write(ply_tetra("<"))
    open("tetra_be.ply", "wb").write(ply_tetra(">"))
    open("points.ply", "wb").write(ply_points())
    open("cube.stl", "wb").write(stl_cube())
    v, t = cube(-0.05, 0.05)
    nodes = [
        {"name": "handle", "mesh": 0},
        {"name": "head", "mesh": 0, "translation": [0.2, 0, 0], "scale": [2, 1, 1]},
    ]
    doc, data = gltf_json(v, t, None, nodes, "box")
    open("two_boxes.glb", "wb").write(glb(doc, data))
    doc, data = gltf_json(TETRA_V, TETRA_F, "tetra.bin", [{"mesh": 0}], "tetra")
    open("tetra.gltf", "w").write(json.dumps(doc, indent=1) + "\n")
    open("tetra.bin", "wb").write(data)
    uri = "data:application/octet-stream;base64," + base64.b64encode(data).decode()
    doc, _ = gltf_json(TETRA_V, TETRA_F, uri, [{"mesh": 0}], "tetra")
    open("tetra_embedded.gltf", "w").write(json.dumps(doc, indent=1) + "\n")


main()
