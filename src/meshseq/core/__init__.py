"""The bottom layer: what every other layer may import and what imports nothing of meshseq above it.

errors (the exception classes), tolerances (named tolerances), sequence (MeshSequence and the one mesh
validator), _fileutil (atomic outputs, transactions, signals, strict JSON), interop (trimesh), jit
(numba availability).  See docs/architecture.md for the layers.
"""
