"""Geometry operators: adjacency, Laplacians, normals and local frames, local coordinates,
mean value coordinates and automatic control meshes."""

from .adjacency import adjacency_matrix, edges, one_rings
from .frames import face_normals, local_coordinates, local_frames, vertex_normals
from .laplacian import cotan_weights, differential_coordinates, edge_weights, laplacian

__all__ = [
    "adjacency_matrix",
    "edges",
    "one_rings",
    "edge_weights",
    "cotan_weights",
    "laplacian",
    "differential_coordinates",
    "face_normals",
    "vertex_normals",
    "local_frames",
    "local_coordinates",
]
