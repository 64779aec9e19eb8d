"""The numba kernels of :mod:`outlinebake.core`, one module per concept.

- :mod:`.parallel`: the serial and parallel variants of the geometry kernels, and
  where the parallel ones may run.
- :mod:`.trees`: the Hilbert-curve trees of :mod:`outlinebake.core.spatial` (builds
  and descents).
- :mod:`.nearest`: the exact point-triangle distance and nearest-triangle search.
- :mod:`.winding`: the ray crossings of the exact winding number.
- :mod:`.intersect`: the face-face test of the self-intersections.
- :mod:`.pairs`: exact triangle-triangle distances (the wrap's certification).
- :mod:`.topology`: whether faces form one closed, wound, manifold surface; the
  connected pieces of a surface.
- :mod:`.faces`: per-face centroids, areas, enclosed volume, folds.
- :mod:`.normals`: the weld, the integrated normals (Algorithm 2) and the miter
  offsets of :mod:`outlinebake.core.normals`.

Importing this package imports none of them (and not numba); each module is
imported where its kernels are first needed, and each kernel compiles on its
first call, its machine code cached on disk (:mod:`outlinebake.core._jit`).
The kernels write into arrays their callers allocate with NumPy.
"""
