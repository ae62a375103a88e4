"""loopsweep.sweep — the batch engine: grids, neighbour-seeded passes, the Parquet store."""
