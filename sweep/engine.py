"""The sweep: strategies' tasks run on an executor, journaled, merged into the census (paper App. D).

    for each strategy (today: NeighbourSeeding, then ResolutionCheck; see sweep.strategy)
        until it asks for no more tasks (its fixed point) or reaches its step limit:
            tasks     the strategy's next pass, from the census so far
            run       the tasks the journal does not hold, on the executor, batch by batch;
                      every finished batch journaled at once (``sweep.runner``: the same
                      runner, resume rule and journal the boundary location uses)
            merge     the strategy takes the pass's rows (journaled or new) into the census
            write     after every census pass the branch table is rewritten
            compact   the pass's journal parts merged into one file, on a thread while the
                      next pass runs

Passes are Jacobi-style — every task of pass k sees the census at the end of pass k−1 —
and every random draw is seeded by the task's key, so the census does not depend on the
executor, the number of workers, on batching, or on being interrupted and resumed: a
resumed run replays the journal, regenerates the same tasks, and solves only those it has
no record of.  Progress goes to an injected callback (the CLI draws tqdm bars).
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Protocol

from .census import Census, Summary
from .executors import Executor, SerialExecutor
from .grid import Grid
from .io.journal import now as _now
from .io.store import Store, versions
from .runner import replay, run_batches
from .strategy import Strategy, default_strategies, solve_settings
from .tasks import DUPLICATE, SOLVED

__all__ = ["Progress", "ProgressFactory", "Summary", "Sweep"]


class Progress(Protocol):
    """One progress display for one pass."""

    def update(self, n: int, **info) -> None:
        """``n`` more tasks done; ``info`` (branches, failures, ...) to show beside the count."""
        ...

    def close(self, **info) -> None:
        """The pass is over; ``info`` as in ``update``."""
        ...


# (total tasks, tasks already done from the journal, label such as "pass 3") -> a display
ProgressFactory = Callable[[int, int, str], Progress]


def _placed(row: dict, task: dict) -> dict:
    """A journaled attempt as the outcome of ``task``.

    The outcome of a solve depends only on what its key hashes (the point's parameters, the
    start, the source branch); where it sits — grid indices, axis values, the source's
    indices, the pass — is the task's, and differs when a store has grown (a new α value
    before the old ones shifts every i).

    Parameters
    ----------
    row : dict
        The journaled attempt row.
    task : dict
        The task of this run with the same key.

    Returns
    -------
    dict
        The row with the task's position fields.
    """
    si, sj, suid = task["source"]
    row = dict(row)
    row.update(
        i=task["i"],
        j=task["j"],
        x_value=task["x_value"],
        y_value=task["y_value"],
        source_i=si if suid else None,
        source_j=sj if suid else None,
        source_uid=suid or None,
        **{"pass": task["pass"]},
    )
    return row


class Sweep:
    """The pass loop over one grid and one store.

    Parameters
    ----------
    grid : Grid
        The plane and its sweep settings.
    store : Store
        An open store (``Store.open``): attempts are journaled to it, the census written.
    executor : Executor, optional
        Where batches run (default ``SerialExecutor()``); entered by ``run``.
    progress : callable, optional
        ``progress(total, initial, label)`` → an object with ``update(n, **info)`` and
        ``close(**info)``, called once per pass; None shows nothing.
    strategies : list of Strategy, optional
        The phases, in order (default ``default_strategies(grid.settings)``).
    """

    def __init__(
        self,
        grid: Grid,
        store: Store,
        executor: Executor | None = None,
        progress: ProgressFactory | None = None,
        strategies: list[Strategy] | None = None,
    ):
        self.grid = grid
        self.store = store
        self.executor = executor if executor is not None else SerialExecutor()
        self.progress = progress
        self.s = grid.settings
        self.settings = solve_settings(self.s)
        self.strategies = strategies if strategies is not None else default_strategies(self.s)
        self.census = Census(grid)

    def run(self, started: str | None = None, journal: dict | None = None) -> Summary:
        """Every strategy to its fixed point, in turn; the branch table written after every
        census pass and at the end.

        Parameters
        ----------
        started : str, optional
            The first run's start time, carried through a resume (default: now).
        journal : dict, optional
            The attempts already journaled, by task key (default: loaded from the store).

        Returns
        -------
        Summary
            Passes, solves, reuse, saddles, failures, branches by N, the ground-state map.
        """
        t0 = time.perf_counter()
        started = started or _now()
        cfg, h = self.grid.config(), self.grid.config_hash()
        if journal is None:
            journal = self.store.load_attempts()
        summ = Summary()
        # (status, stable, escapes) of every attempt of a census pass, by task key: the
        # summary's counts, without holding every row
        all_rows: dict[str, tuple] = {}
        k = 0  # the pass number, counted over every strategy
        # a pass's journal parts are merged into one file (Store.compact) on a thread while the
        # next pass runs: the merge reads the parts back and writes and syncs one file, 0.3–0.7 s
        # after each large pass of the paper's census during which the workers would wait.  One
        # merge at a time, each awaited before the next is queued and before the run returns, so
        # an error in one still ends the run (the merge is crash-safe at every step on its own)
        merging = None
        with self.executor as ex, ThreadPoolExecutor(1, thread_name_prefix="loopsweep-compact") as bg:
            summ.complete = True
            for strat in self.strategies:
                steps, finished = 0, False
                while strat.max_steps is None or steps < strat.max_steps:
                    tasks = strat.tasks(self.census, k)
                    if not tasks:
                        finished = True
                        break
                    self._pass(ex, strat, tasks, k, journal, all_rows, summ)
                    if merging is not None:
                        merging.result()
                    merging = bg.submit(self.store.compact, k)  # the pass's parts as one file
                    steps += 1
                    k += 1
                    if strat.census_pass:
                        self._write(cfg, h, started, summ, complete=False)
                if not finished:
                    summ.complete = False
                    break
            if merging is not None:
                merging.result()
        for strat in self.strategies:
            strat.summarise(summ)
        for status, stable, escapes in all_rows.values():
            summ.escapes += int(escapes or 0)
            if status == DUPLICATE:  # stopped early in a known branch's basin: no failure
                summ.duplicates += 1
            elif status not in SOLVED:  # rtol_not_met: a solved minimum, flagged
                summ.failures += 1
                summ.failure_statuses[status] = summ.failure_statuses.get(status, 0) + 1
            elif not stable:
                summ.saddles += 1
        summ.branches_by_N = dict(sorted(Counter(b.row["N"] for v in self.census.branches.values() for b in v).items()))
        summ.found_by = dict(Counter(b.row["found_by"].split(":")[0] for v in self.census.branches.values() for b in v))
        summ.wall_s = time.perf_counter() - t0
        summ.ground_map = self.census.ground_map()
        self._write(cfg, h, started, summ, complete=summ.complete)
        return summ

    def _pass(
        self, ex: Executor, strat: Strategy, tasks: list[dict], k: int, journal: dict, all_rows: dict, summ: Summary
    ) -> None:
        """Run one pass: journaled tasks reused, the rest solved and journaled batch by
        batch, then the strategy merges every row in task order."""
        known, todo = replay(tasks, journal)
        keys = [t["key"] for t in known]
        rows = journal.take(keys) if hasattr(journal, "take") else [journal[q] for q in keys]
        done = {t["key"]: _placed(r, t) for t, r in zip(known, rows, strict=True)}
        summ.reused += len(done)
        bar = self.progress(len(tasks), len(done), strat.label(k)) if self.progress is not None else None
        counts = strat.census_pass  # census passes show the branch and failure counts
        nb = self.census.size()
        fails = 0
        most = getattr(strat, "batch", 24)
        for rows in run_batches(ex, todo, self.settings, journal=lambda rows: self.store.append(k, rows), most=most):
            for r in rows:
                done[r["task_key"]] = r
                fails += r["status"] not in SOLVED and r["status"] != DUPLICATE
            summ.solves += len(rows)
            if bar is not None:
                bar.update(len(rows), **({"branches": nb, "failures": fails} if counts else {}))
        if strat.census_pass:
            all_rows.update((q, (r["status"], r["stable"], r["escapes"])) for q, r in done.items())
        new = strat.merge(self.census, [done[t["key"]] for t in tasks], k)
        summ.solves_per_pass.append(len(tasks))
        if strat.census_pass:
            summ.passes += 1
        if bar is not None:
            bar.close(**({"branches": nb + new, "new": new, "failures": fails} if counts else {}))

    def _write(self, cfg, h, started, summ: Summary, complete: bool) -> None:
        meta = {
            "config": cfg,
            "config_hash": h,
            "versions": versions(),
            "started": started,
            "finished": _now(),
            "passes": summ.passes,
            "complete": complete,
            "x_axis": self.grid.x_axis,
            "y_axis": self.grid.y_axis,
            "x_values": cfg["x_values"],
            "y_values": cfg["y_values"],
            "grid_name": self.grid.name,
            "solves_per_pass": summ.solves_per_pass,
        }
        self.store.write_results(self.census.branch_rows(), meta)
