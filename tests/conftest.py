import os

# Pin BLAS before numpy loads: these problems (≈200 unknowns) are 3-6x slower threaded.
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
