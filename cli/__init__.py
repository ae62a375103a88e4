"""loopsweep.cli — the ``loopsweep`` command (click)."""
