"""loopsweep: phase diagrams of a closed elastic filament with a phase-separating field.

Subpackages: ``loopsweep.core`` (pure numerics), ``loopsweep.sweep`` (batch engine and
Parquet store), ``loopsweep.cli`` (the ``loopsweep`` command).
"""

__version__ = "0.1.0"
