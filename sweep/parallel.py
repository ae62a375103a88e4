"""Running task batches: in-process for one job, on joblib's loky pool otherwise.

Workers inherit the parent's environment, where the CLI has pinned BLAS to one thread
(OPENBLAS_NUM_THREADS=1 etc.) before numpy loaded; loky additionally caps inner thread
pools at cpu_count // n_jobs.  Batches come back as they finish (unordered); the engine
merges them in a fixed order, so scheduling never changes a result.
"""

from __future__ import annotations

from .tasks import run_chunk


class Executor:
    def __init__(self, jobs: int):
        self.jobs = max(1, int(jobs))
        self._par = None

    def __enter__(self):
        if self.jobs > 1:
            from joblib import Parallel

            self._par = Parallel(n_jobs=self.jobs, backend="loky", return_as="generator_unordered",
                                 batch_size=1, pre_dispatch="2*n_jobs")
            self._par.__enter__()
        return self

    def __exit__(self, *exc):
        if self._par is not None:
            self._par.__exit__(*exc)
            self._par = None
        return False

    def map(self, chunks, settings):
        if not chunks:
            return
        if self._par is None:
            for c in chunks:
                yield run_chunk(c, settings)
            return
        from joblib import delayed

        yield from self._par(delayed(run_chunk)(c, settings) for c in chunks)
