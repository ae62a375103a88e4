"""Per-solve speed against error: now the ``loopsweep bench`` command (sweep/bench.py).

This wrapper pins BLAS to one thread (two threads make problems of this size 3-6x slower)
and passes its arguments on, e.g.

    python benchmarks/solve.py --scene table --repeat 5
    python benchmarks/solve.py --nmode 16 --nmode 32 --nmode 64 --solver newton --json
"""

from __future__ import annotations

import os
import sys

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

from loopsweep.cli.main import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
