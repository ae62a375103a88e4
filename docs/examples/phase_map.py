"""A phase map from Python: a small (α, C) census, computed in memory and drawn to a file.

    python docs/examples/phase_map.py [OUT.png]      # default: phase_map.png in a new temporary folder

A 3 × 3 grid at N_mode = 16 (seconds on two cores; the paper's maps use N_mode = 32 and finer
grids: ``ls.Grid.builtin("alphaC_eps005")``).  tests/test_examples.py runs this file.
"""

import os
import sys
import tempfile

import loopsweep as ls


def main(argv: list[str]) -> int:
    out = argv[1] if len(argv) > 1 else os.path.join(tempfile.mkdtemp(prefix="loopsweep-example-"), "phase_map.png")
    grid = ls.Grid(
        x=("alpha", "16:256:3:log"),  # 16, 64, 256 — an axis string as `loopsweep grid --alpha` takes it
        y=("C", [0.2, 0.3, 0.43]),  # the N = 2|4 boundary crosses it at alpha = 256
        eps=0.05,
        nmode=16,
        convention="table",  # the paper's Table 1 convention, as its figure grids use
    )
    census = ls.run(grid, jobs=1)  # no store: a temporary folder, the census returned in memory
    print(census)
    print(census.ground_states()[["alpha", "C", "N", "morphology", "E"]].to_string(index=False))
    figure = ls.plots.phase_map(census)  # every figure of ls.plots.FIGURES: ls.plots.draw(census, name)
    ls.plots.save(figure.fig, out)
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
