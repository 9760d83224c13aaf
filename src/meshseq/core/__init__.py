"""The bottom layer: what every other layer may import and what imports nothing of meshseq above it.

errors (the exception classes), tolerances (named tolerances), sequence (MeshSequence and the one mesh
validator), _fileutil (atomic outputs, transactions, signals, strict JSON), interop (trimesh), jit
(numba availability).  See docs/architecture.md for the layers.
"""

import os as _os

# numba's parallel kernels run on libgomp's thread pool (the "omp" layer).  By default its workers spin
# after every parallel region; an edit runs a few hundred short regions, so on a busy machine the spinning
# workers take the cores the main thread needs (horse gallop edit, load ~28 on 2 cores, medians of 3 runs
# x 3 alternating processes: 0.95 CPU-s / 4.1 s wall spinning, 0.49 CPU-s / 2.5 s with sleeping workers;
# docs/benchmarks.md "spacetime-report").  Sleeping workers cost ~50 us per wake-up instead.  Read when
# libgomp loads (numba's first parallel call, after this import); a value the user set is kept.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
