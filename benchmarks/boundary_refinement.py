"""Boundaries located from a grid against those from a grid twice as fine (issue 13's must-show).

    python benchmarks/boundary_refinement.py COARSE.boundaries.parquet FINE.boundaries.parquet

The fine grid holds every coarse value plus the midpoints (log-midpoints in α).  Each coarse
row's located point lies on a grid line (fixed α for a segment along C, fixed C for one
along α); the fine rows of the same kind on the same line inside the coarse segment are its
candidates (for an existence limit: also the same N and direction).  Prints, per kind, how
many coarse rows have a fine counterpart and the largest |Δ| of the located point, in the
coarse segment's s (log α for α) and in the parameter itself.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from loopsweep.sweep.io.boundaries import read_boundaries


def line(r) -> tuple[str, float, float, float, float]:
    """(axis, fixed coordinate, located value, segment start, segment end); log α for α."""
    if r.axis == "alpha":
        return "alpha", r.y_a, math.log(r.x), math.log(r.x_a), math.log(r.x_b)
    return r.axis, r.x_a, r.y, r.y_a, r.y_b


def direction(r) -> int:
    """+1 if the branch of an existence limit lives at end a (followed towards b), else −1."""
    return 1 if r.limited == "a" else -1


def main(coarse: str, fine: str) -> int:
    dc, mc = read_boundaries(coarse)
    df, mf = read_boundaries(fine)
    dc, df = dc[dc.kind != "not_found"], df[df.kind != "not_found"]
    print(f"# coarse {coarse}: {len(dc)} located rows; fine {fine}: {len(df)}; tol {mc['tol']:g}")
    fl = [(q, line(q)) for q in df.itertuples()]
    out = {}
    for r in dc.itertuples():
        ax, fixed, v, lo, hi = line(r)
        cands = []
        for q, (qa, qf, qv, _, _) in fl:
            if q.kind != r.kind or qa != ax or not np.isclose(qf, fixed, rtol=1e-9) or not (lo <= qv <= hi):
                continue
            if r.kind == "existence_limit" and (q.N_a != r.N_a or direction(q) != direction(r)):
                continue
            if r.kind != "existence_limit" and {q.N_a, q.N_b} != {r.N_a, r.N_b}:
                continue
            cands.append(qv)
        d = out.setdefault(r.kind, {"n": 0, "matched": 0, "ds": [], "dp": [], "worst": None})
        d["n"] += 1
        if not cands:
            continue
        qv = min(cands, key=lambda c: abs(c - v))
        ds = abs(qv - v) / (hi - lo)
        dp = abs(math.exp(qv) - math.exp(v)) if ax == "alpha" else abs(qv - v)
        d["matched"] += 1
        d["ds"].append(ds)
        d["dp"].append(dp)
        if d["worst"] is None or ds > d["worst"][0]:
            d["worst"] = (ds, f"{ax} at {'C' if ax == 'alpha' else 'alpha'}={fixed:.6g}, N {r.N_a}|{r.N_b}")
    print("kind              coarse  matched   max|ds|     median|ds|  max|dparam|  worst")
    for k, d in out.items():
        if d["ds"]:
            w = d["worst"][1]
            print(
                f"{k:16s}  {d['n']:6d}  {d['matched']:7d}   {max(d['ds']):.2e}    {np.median(d['ds']):.2e}    "
                f"{max(d['dp']):.2e}     {w}"
            )
        else:
            print(f"{k:16s}  {d['n']:6d}  {d['matched']:7d}")
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2]))
