"""Small compressed glTF binaries made at test time with the real encoders (DracoPy's Draco
encoder, meshoptimizer's through the ``meshopt`` package), laid out as glTF exporters write
them (Blender's Draco export, gltf-transform's ``meshopt``): nothing is downloaded."""

from __future__ import annotations

import numpy as np

from forcerig.io.glb import pack_glb


def _scene(document: dict) -> dict:
    document.update(asset={"version": "2.0", "generator": "forcerig tests"},
                    nodes=[{"mesh": 0}], scenes=[{"nodes": [0]}], scene=0)
    return document


def _bounds(vertices):
    return {"min": vertices.min(axis=0).tolist(), "max": vertices.max(axis=0).tolist()}


def draco_glb(vertices, faces, *, uv=None, quantization_bits: int = 16,
              drop_position_id: bool = False) -> bytes:
    """A GLB whose one primitive is ``KHR_draco_mesh_compression``-compressed, as Blender's
    exporter writes it (the accessors without bufferViews, the Draco data in one view)."""
    import DracoPy

    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.uint32)
    encoded = DracoPy.encode(vertices, faces, quantization_bits=quantization_bits,
                             tex_coord=None if uv is None else np.asarray(uv, np.float64),
                             preserve_order=True)
    ids = {a["attribute_type"]: a["unique_id"] for a in DracoPy.decode(encoded).attributes}
    attributes = {"POSITION": 0}
    draco_ids = {"POSITION": ids[0] if not drop_position_id else 99}
    accessors = [dict(componentType=5126, count=len(vertices), type="VEC3",
                      **_bounds(vertices)),
                 dict(componentType=5125, count=int(faces.size), type="SCALAR")]
    if uv is not None:
        attributes["TEXCOORD_0"] = 2
        draco_ids["TEXCOORD_0"] = ids[3]
        accessors.append(dict(componentType=5126, count=len(vertices), type="VEC2"))
    blob = encoded + b"\0" * (-len(encoded) % 4)
    document = {
        "extensionsUsed": ["KHR_draco_mesh_compression"],
        "extensionsRequired": ["KHR_draco_mesh_compression"],
        "buffers": [{"byteLength": len(blob)}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(encoded)}],
        "accessors": accessors,
        "meshes": [{"primitives": [{
            "attributes": attributes, "indices": 1, "mode": 4,
            "extensions": {"KHR_draco_mesh_compression": {"bufferView": 0,
                                                          "attributes": draco_ids}}}]}],
    }
    return pack_glb(_scene(document), blob)


def meshopt_glb(vertices, faces, *, extension: str = "EXT_meshopt_compression",
                lie_count: int | None = None) -> bytes:
    """A GLB whose vertex and index bufferViews are meshopt-compressed, as gltf-transform's
    ``meshopt`` writes them: the data in buffer 0 (the BIN chunk), the views in a fallback
    buffer 1 that holds nothing."""
    import meshopt

    vertices = np.ascontiguousarray(vertices, dtype=np.float32)
    indices = np.ascontiguousarray(faces, dtype=np.uint32).reshape(-1)
    encoded_vertices = meshopt.encode_gltf_buffer(vertices, "ATTRIBUTES")
    encoded_indices = meshopt.encode_gltf_buffer(indices, "TRIANGLES")
    index_at = len(encoded_vertices) + (-len(encoded_vertices) % 4)
    blob = encoded_vertices + b"\0" * (index_at - len(encoded_vertices)) + encoded_indices
    blob += b"\0" * (-len(blob) % 4)
    plain = vertices.nbytes + indices.nbytes
    document = {
        "extensionsUsed": [extension],
        "extensionsRequired": [extension],
        "buffers": [{"byteLength": len(blob)},
                    {"byteLength": plain, "extensions": {extension: {"fallback": True}}}],
        "bufferViews": [
            {"buffer": 1, "byteOffset": 0, "byteLength": vertices.nbytes, "byteStride": 12,
             "target": 34962,
             "extensions": {extension: {"buffer": 0, "byteOffset": 0,
                                        "byteLength": len(encoded_vertices), "byteStride": 12,
                                        "count": lie_count or len(vertices),
                                        "mode": "ATTRIBUTES"}}},
            {"buffer": 1, "byteOffset": vertices.nbytes, "byteLength": indices.nbytes,
             "target": 34963,
             "extensions": {extension: {"buffer": 0, "byteOffset": index_at,
                                        "byteLength": len(encoded_indices), "byteStride": 4,
                                        "count": len(indices), "mode": "TRIANGLES"}}}],
        "accessors": [dict(bufferView=0, componentType=5126, count=len(vertices), type="VEC3",
                           **_bounds(vertices)),
                      dict(bufferView=1, componentType=5125, count=len(indices),
                           type="SCALAR")],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "mode": 4}]}],
    }
    return pack_glb(_scene(document), blob)
