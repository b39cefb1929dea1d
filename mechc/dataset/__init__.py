"""Datasets at scale (`mechc sample`, docs/datasets.md): sampling plans over the params'
ranges (``sampling``), the run's spec (``spec``), the Zarr store and its chunk writes
(``store``), a chunk's work on a worker (``work``), the dask engine (``engine``), labels
(``labels``), the run from spec to store (``build``) and reading a dataset back
(``open_dataset``, in ``reading``). Nothing here is imported by `mechc check`; this
package's own module imports nothing, so that `mechc --help` can read the constants below.
"""

from __future__ import annotations

__all__ = ["KEEPS", "METHODS", "open_dataset"]

#: --method: the sampling plans (``sampling``)
METHODS = ("sobol", "lhs", "uniform", "grid")
#: --keep: every design, those that assemble at every sample, those that assemble at some
KEEPS = ("all", "valid", "partly")


def open_dataset(path, **kwargs):
    """The dataset at ``path`` as an ``xarray.Dataset`` (see ``reading.open_dataset``)."""
    from .reading import open_dataset as _open

    return _open(path, **kwargs)
