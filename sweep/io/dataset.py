"""The census as an xarray Dataset on the grid's axes (``loopsweep export X.nc`` and
``Census.to_xarray``)."""

from __future__ import annotations

import json

import numpy as np

from ...core.energy import PARTS


def to_dataset(df, meta: dict, xr, source: str = ""):
    """The census as an xarray Dataset on the grid's axes (see ``export``'s help).

    Parameters
    ----------
    df : pandas.DataFrame
        The branch table (``read_results``).
    meta : dict
        Its provenance (x_axis, y_axis, x_values, y_values, config, ...).
    xr : module
        xarray.
    source : str
        The store's name, kept as an attribute.

    Returns
    -------
    xarray.Dataset
    """
    xa, ya = meta["x_axis"], meta["y_axis"]
    xv, yv = np.asarray(meta["x_values"], float), np.asarray(meta["y_values"], float)
    nx, ny = xv.size, yv.size
    d = df.sort_values(["i", "j", "E"], kind="stable")
    rank = d.groupby(["i", "j"]).cumcount().to_numpy()
    nb = int(rank.max()) + 1 if len(d) else 0
    ii, jj = d["i"].to_numpy(int), d["j"].to_numpy(int)
    per_branch = {"N": -1, "stable": False, "E": np.nan, **{p: np.nan for p in PARTS}}
    data = {}
    for name, fill in per_branch.items():
        arr = np.full((nx, ny, nb), fill, dtype=np.asarray(fill).dtype if name != "N" else np.int32)
        if name in d.columns:
            arr[ii, jj, rank] = d[name].to_numpy()
        data[name] = ((xa, ya, "branch"), arr)
    g = d[d["is_ground_state"].astype(bool)]
    g = g[~g.duplicated(["i", "j"])]  # one ground state a point (the lowest E, as sorted)
    gi, gj = g["i"].to_numpy(int), g["j"].to_numpy(int)
    for name, fill in (("N", -1), ("E", np.nan), *((p, np.nan) for p in PARTS)):
        arr = np.full((nx, ny), fill, dtype=np.int32 if name == "N" else float)
        if name in g.columns:
            arr[gi, gj] = g[name].to_numpy()
        data[f"ground_{name}"] = ((xa, ya), arr)
    data["n_branches"] = ((xa, ya), np.bincount(ii * ny + jj, minlength=nx * ny).reshape(nx, ny).astype(np.int32))
    attrs = {
        "title": "loopsweep census",
        "source": source,
        "x_axis": xa,
        "y_axis": ya,
        "ground_N_missing": "-1 where a point has no branch (N -1 and E NaN pad the branch dimension)",
        "loopsweep": json.dumps(meta, default=str),
    }
    for k in ("complete", "config_hash", "started", "finished", "grid_name", "version"):
        if k in meta and meta[k] is not None:
            v = meta[k]
            attrs[k] = int(v) if isinstance(v, bool) else v
    ds = xr.Dataset(data, coords={xa: xv, ya: yv, "branch": np.arange(nb)}, attrs=attrs)
    ds["N"].attrs["missing"] = -1
    ds["ground_N"].attrs["missing"] = -1
    return ds
