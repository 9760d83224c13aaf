"""Geometry operators: adjacency, Laplacians, normals and local frames, local coordinates,
mean value coordinates and automatic control meshes."""

from .adjacency import adjacency_matrix, edges, one_rings
from .frames import face_normals, local_coordinates, local_frames, vertex_normals
from .control import box_mesh, close_holes, control_mesh, signed_volume
from .mvc import mean_value_coordinates, winding_numbers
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
    "mean_value_coordinates",
    "winding_numbers",
    "control_mesh",
    "close_holes",
    "box_mesh",
    "signed_volume",
]
