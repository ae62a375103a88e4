"""The metastable branches at one parameter point: every minimum a small census found there.

    python docs/examples/branches_at_point.py

A census does more than a multi-start solve at the point: warm starts from the neighbours'
branches find minima no seed reaches.  A 2 × 2 grid at N_mode = 16 around (α, C) = (256, 0.43),
the table energy convention.  tests/test_examples.py runs this file.
"""

import sys

import loopsweep as ls


def main(argv: list[str]) -> int:
    # nmode=16 keeps it quick; the paper's figures use nmode=32
    grid = ls.Grid(x=("alpha", [64, 256]), y=("C", [0.3, 0.43]), nmode=16, convention="table")
    census = ls.run(grid)
    here = census.at(alpha=256, C=0.43)  # the nearest grid point's branches, lowest E first
    columns = ["N", "morphology", "E", "E_bend", "E_well", "E_interface", "min_eig", "is_ground_state", "found_by"]
    print(f"{len(here)} metastable branch(es) at alpha=256, C=0.43 (nmode 16, table convention):")
    print(here[columns].to_string(index=False, float_format=lambda v: f"{v:.5g}"))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
