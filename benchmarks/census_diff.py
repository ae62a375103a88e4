"""Compare two censuses branch by branch, modulo the O(2) symmetry (issue 14).

Two runs of the same grid whose numerics differ in round-off (a cheaper Hessian, another
tie rule) may store a branch as another copy of its orbit — shifted in σ or reversed —
and with different last bits; the comparison that matters is whether the same minima
were found.  For every point, each branch of A is matched to the branch of B of the same
N with the smallest distance modulo shift and reversal (``core.distance``); a match needs
|ΔE| ≤ --etol·max(1, |E|) and distance ≤ --dtol·max(1, ‖x‖).

    python benchmarks/census_diff.py A.parquet B.parquet [--etol 1e-9] [--dtol 1e-5]

Prints: branches in each, matched, bit-identical, matched as another copy (shifted or
reversed), unmatched in either (with point, N, E, min_eig; for a branch of A, its nearest
branch of B with the same N and the bound √n·KKT/min_eig on how far two converged solves of
one minimum can lie apart along its softest mode), max |ΔE| relative and max distance over
matches, and ground-state changes.  Exit status 1 when any branch is unmatched, 2 when
the two files are not the same grid.

Default tolerances: two converged solves of the same minimum differ in the state by about
the KKT residual (≤ 1e-8) over the smallest curvature — ≲ 1e-5 for min_eig ≳ 1e-3, most of a
census; a marginal branch (min_eig near 0) can differ by more and then shows as unmatched,
which is a reason to look, not a false match — and, E being stationary there, in E by
≲ 1e-10 relative; distinct branches of one point are ≥ 0.4 apart in the state (measured on
the paper's plane, core/distance.py).  Coefficients of different N_mode are compared after
zero-padding the shorter (``core.state.resample``, exact on the coarser span).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import pandas as pd

from loopsweep.core.distance import match
from loopsweep.core.state import resample
from loopsweep.sweep.io.store import read_results


def _branches(path: str):
    df, _ = read_results(path)
    out: dict[tuple[int, int], list[dict]] = {}
    where: dict[tuple[int, int], tuple[float, float]] = {}
    for r in df.itertuples(index=False):
        x = np.concatenate([r.coef_h, r.coef_k, r.coef_c]).astype(float)
        N = -1 if pd.isna(r.N) else int(r.N)
        key = (int(r.i), int(r.j))
        row = {"N": N, "E": float(r.E), "x": x, "nc": len(r.coef_h), "min_eig": float(r.min_eig), "kkt": float(r.kkt)}
        row["verify"] = getattr(r, "verify_status", None)  # the resolution check's verdict (None: not re-checked)
        out.setdefault(key, []).append(row)
        where[key] = (float(r.x_value), float(r.y_value))
    return out, where


def _common(xa: np.ndarray, nca: int, xb: np.ndarray, ncb: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Both states at the larger N_mode (zero-padding the other)."""
    if nca == ncb:
        return xa, xb, nca
    nc = max(nca, ncb)
    m = (nc - 1) // 2
    return (resample(xa, nca, m) if nca < nc else xa), (resample(xb, ncb, m) if ncb < nc else xb), nc


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--etol", type=float, default=1e-9, help="|ΔE| / max(1, |E|) for a match")
    ap.add_argument("--dtol", type=float, default=1e-5, help="distance / max(1, ‖x‖) for a match")
    ap.add_argument(
        "--csv",
        default=None,
        help="write every unmatched branch to this CSV: side, point, N, E, min_eig, the resolution check's verdict, "
        "and the nearest branch of the same N at the point in the other file (relative ΔE, distance)",
    )
    a = ap.parse_args()
    (A, wa), (B, wb) = _branches(a.a), _branches(a.b)
    off = [k for k in set(wa) & set(wb) if not np.allclose(wa[k], wb[k], rtol=1e-12, atol=0.0)]
    if off:
        print(
            f"census_diff: the two files are different grids (point {off[0]}: {wa[off[0]]} against {wb[off[0]]})",
            file=sys.stderr,
        )
        return 2
    na = sum(map(len, A.values()))
    nb = sum(map(len, B.values()))
    matched = identical = copies = 0
    max_de = max_d = 0.0
    unmatched_a, used_b = [], set()
    for key, rows in sorted(A.items()):
        cand = B.get(key, [])
        for ra in rows:
            best = None
            for ib, rb in enumerate(cand):
                if rb["N"] != ra["N"] or (key, ib) in used_b:
                    continue
                xa, xb, nc = _common(ra["x"], ra["nc"], rb["x"], rb["nc"])
                m = match(xa, xb, nc)
                if not np.isfinite(m.distance):
                    continue
                if best is None or m.distance < best[1].distance:
                    best = (ib, m, xa, xb)
            if best is None:
                unmatched_a.append((key, ra, None))
                continue
            ib, m, xa, xb = best
            rb = cand[ib]
            de = abs(ra["E"] - rb["E"]) / max(1.0, abs(ra["E"]))
            dd = m.distance / max(1.0, float(np.linalg.norm(ra["x"])))
            if not (de <= a.etol and dd <= a.dtol):  # (NaN is no match)
                unmatched_a.append((key, ra, (de, dd, rb)))
                continue
            used_b.add((key, ib))
            matched += 1
            max_de, max_d = max(max_de, de), max(max_d, dd)
            if np.array_equal(ra["x"], rb["x"]) and ra["E"] == rb["E"]:
                identical += 1
            elif float(np.linalg.norm(xa - xb)) > 10 * m.distance + 1e-12:
                copies += 1  # nearer as a shifted or reversed image than as stored
    unmatched_b = [
        (key, rb, None) for key, rows in sorted(B.items()) for ib, rb in enumerate(rows) if (key, ib) not in used_b
    ]

    def ground(T):
        return {k: min(rows, key=lambda r: r["E"])["N"] for k, rows in T.items()}

    ga, gb = ground(A), ground(B)
    gchange = sorted(k for k in set(ga) | set(gb) if ga.get(k) != gb.get(k))
    print(f"branches           A {na}, B {nb}")
    print(f"matched            {matched} (bit-identical {identical}; stored as another copy of the orbit {copies})")
    print(f"max over matches   |ΔE|/max(1,|E|) {max_de:.2e}, distance/max(1,‖x‖) {max_d:.2e}")
    for label, lst in (("only in A", unmatched_a), ("only in B", unmatched_b)):
        print(f"{label:<18} {len(lst)}")
        for (i, j), r, near in lst:
            print(f"    point ({i}, {j})  N = {r['N']}  E = {r['E']:.10g}  min_eig {r['min_eig']:.2g}")
            if near is not None:  # the nearest branch of the same N in B, outside the tolerances
                de, dd, rb = near
                # a converged state is fixed only to ~‖r‖₂/min_eig ≤ √n·KKT/min_eig along its softest mode
                soft = np.sqrt(r["x"].size) * max(r["kkt"], rb["kkt"]) / max(min(r["min_eig"], rb["min_eig"]), 1e-300)
                print(
                    f"        nearest in B: |ΔE|/max(1,|E|) {de:.1e}, distance/max(1,‖x‖) {dd:.1e} "
                    f"(√n·KKT/min_eig = {soft / max(1.0, float(np.linalg.norm(r['x']))):.1e})"
                )
    print(f"ground-state N changed at {len(gchange)} point(s)" + (f": {gchange}" if gchange else ""))
    if a.csv:
        out = []
        for side, lst, other, wh in (("A", unmatched_a, B, wa), ("B", unmatched_b, A, wb)):
            for (i, j), r, _ in lst:
                near = [q for q in other.get((i, j), []) if q["N"] == r["N"]]
                de = dd = float("nan")
                if near:
                    q = min(near, key=lambda q: abs(q["E"] - r["E"]))
                    xa, xb, nc = _common(r["x"], r["nc"], q["x"], q["nc"])
                    de = abs(r["E"] - q["E"]) / max(1.0, abs(r["E"]))
                    dd = match(xa, xb, nc).distance / max(1.0, float(np.linalg.norm(r["x"])))
                x, y = wh[(i, j)]
                out.append({"only_in": side, "i": i, "j": j, "x_value": x, "y_value": y, "N": r["N"], "E": r["E"],
                            "min_eig": r["min_eig"], "verify_status": r["verify"], "nearest_dE_rel": de,
                            "nearest_distance_rel": dd})  # fmt: skip
        pd.DataFrame(out).to_csv(a.csv, index=False, float_format="%.10g")
        print(f"unmatched branches -> {a.csv}")
    return 1 if unmatched_a or unmatched_b else 0


if __name__ == "__main__":
    sys.exit(main())
