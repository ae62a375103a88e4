"""``loopsweep export``: a results store as CSV, NetCDF (through xarray) or plain Parquet."""

from __future__ import annotations

import json
import os

import click

from ..errors import OK, OutputError
from .app import cli

FORMATS = {".csv": "csv", ".nc": "netcdf", ".parquet": "parquet", ".pq": "parquet"}
COEF_COLUMNS = ("coef_h", "coef_k", "coef_c")  # list columns: the state's Fourier coefficients
EXPORT_EXTRA = "pip install 'loopsweep[export]'"


@cli.command()
@click.argument("results", metavar="RESULTS", type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--output",
    required=True,
    type=click.Path(dir_okay=False),
    help="X.csv (the branch table), X.nc (NetCDF on the grid's axes, needs the export extra) or X.parquet "
    "(the branch table without loopsweep's metadata)",
)
@click.option(
    "--no-coefficients",
    "no_coefficients",
    is_flag=True,
    help="CSV: drop the coefficient columns coef_h, coef_k, coef_c (by default each is a JSON list)",
)
@click.option("--force", is_flag=True, help="replace an existing OUTPUT")
def export(results, output, no_coefficients, force):
    """Write a results store as CSV, NetCDF (xarray) or plain Parquet.

    \b
    X.csv      one row per (grid point, branch), the store's columns; the coefficient
               lists as JSON text (or dropped with --no-coefficients)
    X.nc       an xarray Dataset: dims the grid's two axes and `branch` (branches at a point,
               by increasing E); ground_N, ground_E and ground_<part> at every point, N, E,
               stable and each part per branch; the store's provenance as attributes
    X.parquet  the branch table as a plain Parquet file (no loopsweep metadata)

    \b
    Example:
      loopsweep export demo.parquet -o demo.nc
    """
    fmt = _check_output(output, force)
    if fmt == "netcdf":
        xr = _xarray()
    # the store's reader and pandas load only when a command reads a store
    from ..sweep.io.dataset import to_dataset
    from ..sweep.io.store import read_results

    df, meta = read_results(results)
    if fmt == "csv":
        _write(output, lambda tmp: branch_csv(df, coefficients=not no_coefficients).to_csv(tmp, index=False))
    elif fmt == "parquet":
        _write(output, lambda tmp: _plain_parquet(df, tmp))
    else:
        ds = to_dataset(df, meta, xr, source=os.path.basename(results))
        _write(output, lambda tmp: ds.to_netcdf(tmp, engine="h5netcdf"))
    click.echo(f"wrote {len(df)} branch row(s) of {results} to {output}", err=True)
    return OK


def _check_output(output: str, force: bool) -> str:
    """The format named by the suffix (OutputError for any other suffix, or an existing file without --force)."""
    suffix = os.path.splitext(output)[1].lower()
    if suffix not in FORMATS:
        raise OutputError(
            f"-o {output}: choose the format by the suffix: .csv, .nc or .parquet, not {suffix or 'no suffix'}"
        )
    if os.path.isdir(output):
        raise OutputError(f"-o {output} is a folder")
    folder = os.path.dirname(os.path.abspath(output))
    if not os.path.isdir(folder):
        raise OutputError(f"-o: folder {folder} does not exist")
    if os.path.exists(output) and not force:
        raise OutputError(f"-o {output} exists; use --force to replace it, or choose another name")
    return FORMATS[suffix]


def _xarray():
    try:
        import h5netcdf  # noqa: F401 - the engine to_netcdf is given
        import h5py  # noqa: F401 - the library h5netcdf writes through
        import xarray
    except ImportError:
        raise OutputError(f"export to NetCDF needs xarray, h5netcdf and h5py: {EXPORT_EXTRA}") from None
    return xarray


def _write(output: str, write) -> None:
    """``write(tmp)`` to a temporary name beside ``output``, then put it in place."""
    tmp = os.path.join(
        os.path.dirname(os.path.abspath(output)), f".tmp-export-{os.getpid()}-{os.path.basename(output)}"
    )
    try:
        write(tmp)
        os.replace(tmp, output)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _json_list(v) -> str | None:
    if v is None:
        return None
    return json.dumps([float(a) for a in v])


def branch_csv(df, coefficients: bool = True):
    """The branch table for CSV: the coefficient lists as JSON text, or dropped."""
    out = df.copy()
    for c in COEF_COLUMNS:
        if c in out.columns:
            if coefficients:
                out[c] = [_json_list(v) for v in out[c]]
            else:
                out = out.drop(columns=c)
    return out


def _plain_parquet(df, path: str) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df, preserve_index=False)
    pq.write_table(table.replace_schema_metadata(None), path)
