"""Reading a dataset that `mechc sample` wrote back: ``open_dataset(path)`` is an
``xarray.Dataset`` over the store, lazily (dask arrays: nothing is read until it is used),
with named dimensions, coordinates (the params' and, for one topology, the points' and drives'
names) and the store's metadata in ``attrs``.
"""

from __future__ import annotations

import json
import os
from typing import Any

__all__ = ["DatasetError", "open_dataset"]


class DatasetError(ValueError):
    """The path holds no dataset that mechc can read: ``path`` and ``reason``."""

    def __init__(self, path, reason: str):
        self.path, self.reason = path, reason
        super().__init__(f"cannot open `{path}` as a mechc dataset: {reason}")


def open_dataset(path: str | os.PathLike, *, chunks: Any = "auto",
                 incomplete: bool = False):
    """The dataset at ``path`` (a `.zarr` folder or a URL) as an ``xarray.Dataset``.

    Dimensions: ``design``, ``sample``, ``point``, ``xy``, ``phi`` (the times, then each
    drive), ``param``, ``measure`` (``M``: design, measure, sample; a file with measures),
    ``topology`` and those of the structure matrices and graphs
    (docs/datasets.md). ``chunks`` is passed to xarray (``None``: numpy arrays, read at once).
    A dataset whose run did not finish is refused unless ``incomplete=True`` (its missing
    chunks read as NaN, ``valid`` false and labels −1).
    """
    import xarray as xr

    from .store import StoreProblem, read_state

    url = os.fspath(path)
    try:
        meta = read_state(url)
    except StoreProblem as exc:
        raise DatasetError(url, exc.reason) from None
    if meta is None:
        raise DatasetError(url, "no such dataset")
    if meta.get("state") != "complete" and not incomplete:
        raise DatasetError(url, "its run did not finish: run the same `mechc sample` command "
                                "again to complete it (or pass incomplete=True)")
    ds = xr.open_zarr(url, consolidated=False, zarr_format=3, chunks=chunks,
                      drop_variables=["_done"])
    tops = meta["topologies"]
    coords = {"param": list(meta["param_names"]), "xy": ["x", "y"]}
    if len(tops) == 1:
        t = tops[0]
        coords.update(point=t["points"], point_to=t["points"], phi=["time", *t["drives"]],
                      body=t["bodies"])
        if t["wheels"] and "wheel" in ds.dims:
            coords["wheel"] = t["wheels"]
        if ds.sizes.get("drive"):
            coords["drive"] = t["drives"]
    coords["topology"] = [f"{t['file']}:{t['mechanism']}" for t in tops]
    coords["measure"] = list(meta.get("measure_names", ()))
    ds = ds.assign_coords({k: v for k, v in coords.items() if k in ds.dims})
    ds.attrs.clear()  # (the store's raw `mechc` attribute: given below, key by key)
    attrs = {k: v for k, v in meta.items() if k not in ("spec",)}
    attrs["spec"] = json.dumps(meta["spec"])
    attrs["topologies"] = json.dumps(tops)
    attrs["codes"] = json.dumps(meta["codes"])
    attrs["param_names"] = list(meta["param_names"])
    attrs["measure_names"] = list(meta.get("measure_names", ()))
    attrs["measure_units"] = list(meta.get("measure_units", ()))
    ds.attrs.update(attrs)
    if "M" in ds:  # (each measure's unit: an attribute, and a coordinate along `measure`)
        ds["M"].attrs["units"] = list(meta["measure_units"])
        ds = ds.assign_coords(measure_unit=("measure", list(meta["measure_units"])))
    for name, key in (("assembly", "assembly"), ("grashof", "grashof")):
        if name in ds:
            ds[name].attrs["codes"] = list(meta["codes"][key])
    if len(tops) == 1:
        units = dict(zip(tops[0]["params"], tops[0]["param_units"]))
        ds["params"].attrs["units"] = [units.get(n, "") for n in meta["param_names"]]
        ds["P"].attrs["units"] = tops[0]["length_unit"]
    return ds
