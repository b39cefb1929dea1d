"""Writing `.npz` files fast, in numpy's own format, with progress: what `Result.save` uses.

A `.npz` is a zip archive of `.npy` files, and ``numpy.load`` reads what this module writes
exactly as it reads ``numpy.savez``'s. Two things differ from ``numpy.savez``:

- The data of a large array goes into the archive straight from the array's memory, in chunks
  of 16 MiB, rather than through a copy of each chunk (``tobytes``). The result file's ``P``
  is a transposed view of the runtime's positions (each point's x, then its y, over all the
  samples, in one run of memory each): it is written in Fortran order (the `.npy` header's
  ``fortran_order``, which ``numpy.load`` reads as any other), one run at a time and without
  a copy, where C order would gather every value (0.15 s for 3 M four-bar samples). Any
  other array that is not contiguous is copied one chunk at a time.
  After every chunk a ``progress(done, total)`` callback is told how many bytes of array data
  are written, so that a caller can show a progress bar for a file of hundreds of megabytes.
- Compression is a choice, off by default: deflate costs about 30 s per GB of the result's
  floating-point data and only halves it (docs/performance.md). With ``compress=True`` the
  entries are deflated at level 1, which compresses these arrays as well as the default
  level 6 of ``numpy.savez_compressed`` and is faster.

Arrays of Python objects are refused (as ``numpy.load``'s ``allow_pickle=False`` would refuse
them). The archive is written to an open binary file; `runtime/files.py` makes the writing
atomic.
"""

from __future__ import annotations

import itertools
import zipfile
from collections.abc import Callable, Mapping
from typing import Any, BinaryIO

import numpy as np

__all__ = ["CHUNK", "Progress", "data_bytes", "write_npz"]

#: The bytes of array data written between two progress reports.
CHUNK = 16 * 1024 * 1024

#: ``progress(done, total)``: bytes of array data written so far, of ``total``.
Progress = Callable[[int, int], object]


def data_bytes(arrays: Mapping[str, np.ndarray]) -> int:
    """The bytes of array data in ``arrays`` (about the size of the uncompressed file)."""
    return sum(np.asarray(a).nbytes for a in arrays.values())


def write_npz(f: BinaryIO, arrays: Mapping[str, np.ndarray], *, compress: bool = False,
              progress: Progress | None = None) -> None:
    """Write ``arrays`` (name -> array) to ``f`` as a `.npz` archive; deflated when
    ``compress``; ``progress(done, total)`` is called as the data is written."""
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    total = data_bytes(arrays)
    done = 0

    def wrote(n: int) -> None:
        nonlocal done
        done += n
        if progress is not None:
            progress(done, total)

    with zipfile.ZipFile(f, mode="w", compression=method, allowZip64=True,
                         compresslevel=1 if compress else None) as zf:
        for name, value in arrays.items():
            array = np.asanyarray(value)
            if array.dtype.hasobject:
                raise ValueError(f"`{name}` holds Python objects: it cannot go in a .npz "
                                 f"without pickling")
            with zf.open(name + ".npy", "w", force_zip64=True) as out:
                _write_array(out, array, wrote)


def _write_array(out, array: np.ndarray, wrote: Callable[[int], None]) -> None:
    """One `.npy` entry: numpy's header, then the data in C order (or Fortran order for an
    array that is Fortran-contiguous only, as numpy writes it)."""
    fmt = np.lib.format
    runs = _fortran_runs(array)
    if runs is None and (array.nbytes <= CHUNK or array.ndim == 0):
        fmt.write_array(out, array, allow_pickle=False)
        wrote(array.nbytes)
        return
    header = fmt.header_data_from_array_1_0(array)
    if runs is not None:
        header["fortran_order"] = True
    try:
        fmt.write_array_header_1_0(out, header)
    except ValueError:  # (a header over 64 KiB: numpy's format 2.0 takes it)
        fmt.write_array_header_2_0(out, header)
    if runs is not None:
        for run in runs:
            out.write(run.view(np.uint8).data)
            wrote(run.nbytes)
        return
    if array.flags.c_contiguous or array.flags.f_contiguous:
        data = (array if array.flags.c_contiguous else array.T).reshape(-1).view(np.uint8)
        for start in range(0, data.size, CHUNK):
            piece = data[start:start + CHUNK]
            out.write(piece.data)
            wrote(piece.size)
        return
    rows = max(1, CHUNK // max(1, array[0].nbytes))  # a view in neither order: chunks of rows
    for start in range(0, array.shape[0], rows):
        piece = np.ascontiguousarray(array[start:start + rows])
        out.write(piece.reshape(-1).view(np.uint8).data)
        wrote(piece.nbytes)


#: Runs of memory shorter than this, or more of them than MAX_RUNS, are gathered instead (one
#: write per run would cost more than the copy).
MIN_RUN = 512
MAX_RUNS = 1 << 16


def _fortran_runs(array: np.ndarray) -> list[np.ndarray] | None:
    """An array that is neither C- nor Fortran-contiguous but whose first axis is (a result's
    ``P``, a transposed view of the runtime's point-major positions): its data in Fortran order
    as contiguous runs along that axis, in the order Fortran order visits them, or None when
    it is not such an array. The entry is then written with
    ``fortran_order``, straight from memory, where C order would copy all of it (for a
    result's ``P`` from 64 samples on)."""
    if (array.ndim < 2 or array.flags.c_contiguous or array.flags.f_contiguous
            or array.strides[0] != array.itemsize or array.size == 0
            or array.shape[0] * array.itemsize < MIN_RUN
            or array.size // array.shape[0] > MAX_RUNS):
        return None  # (short runs, or very many: one write each would cost more than a copy)
    runs = []
    for index in itertools.product(*(range(k) for k in reversed(array.shape[1:]))):
        key: tuple[Any, ...] = (slice(None), *reversed(index))  # (Fortran: the last outermost)
        runs.append(array[key])
    return runs
