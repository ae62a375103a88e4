"""The frozen parameters object: model parameters, resolution and energy convention.

Everything that defines one minimisation problem lives here and nowhere else, so that a
result can carry the exact object that produced it (``Params.to_dict``) and a store can
hash it.  Validation happens once, on construction, with a message naming the bad value
(``loopsweep.errors.ParamError``, a ``ValueError``); the CLI turns that into a one-line error and exit status 2.

Energy convention (SPEC §2): ``equations`` uses the paper's formulas
E_bend = ½∫(κ−κ0 c)² h dσ and E_metric = β/2 ∫(h−1)² dσ; ``table`` drops both ½ factors,
which is what the paper's Table 1 fits.  The two are related by
E_table(α) = 2·E_equations(α/2), so they place the same shapes at α a factor 2 apart.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from ..errors import ParamError

CONVENTIONS = ("equations", "table")
# Largest magnitude accepted for α, β and κ0.  The energy's terms scale as α, β and κ0²; beyond
# 1e6 (κ0² = 1e12) they differ from the O(1) geometric terms by more than twelve orders of
# magnitude, so double precision no longer resolves a minimum (and κ0 ~ 1e154 overflows E to
# inf).  The paper's planes use α ≤ 1024, β = 20, |κ0| ≤ 6; the flow checks use β = 1e5.
# β is the exception: a stiff metric drives h − 1 ~ tension/β to zero, so E_metric ~ 1/β
# shrinks instead of growing, and β = 1e8 converges to the β = 20 shape
# (tests/test_hardcases.py); up to 1e10, h − 1 stays six orders above h's round-off.
MAX_MAGNITUDE = 1e6
MAX_BETA = 1e10


def default_nx(nmode: int) -> int:
    """Quadrature points when none are given: 4·N_mode (the paper's 128 at N_mode = 32, 256 at 64).

    Parameters
    ----------
    nmode : int
        Fourier modes per field.

    Returns
    -------
    int
        4·nmode, above the 3/2 de-aliasing rule (3·N_mode) with a margin for the quartic and
        non-polynomial integrands (W(c)h, (∂σc)²/h, cos θ).
    """
    return 4 * int(nmode)


@dataclass(frozen=True)
class Params:
    """Nondimensional model parameters plus discretisation.

    alpha   mixing strength α (> 0)
    beta    stretching stiffness β (> 0)
    eps     interface width ε (> 0)
    kappa0  spontaneous-curvature coupling κ0 (any real)
    m       turning number (non-zero integer)
    C       total coverage, (1/2π)∫ c h dσ, in (0, 1)
    nmode   Fourier modes per field, N_mode ≥ 3
    nx      quadrature points, ≥ 2·N_mode + 2 (so every retained mode is resolved); None (the
            default) means 4·N_mode (``default_nx``), so N_mode = 32 gives the paper's 128
    convention  'equations' (default) or 'table'
    closure     impose the closure pair (True) or only turning + mass (False)
    """

    alpha: float = 64.0
    beta: float = 20.0
    eps: float = 0.05
    kappa0: float = 3.0
    m: int = 1
    C: float = 0.43
    nmode: int = 32
    # None -> default_nx(nmode) on construction, so an instance always holds an int
    nx: int = None  # type: ignore[assignment]
    convention: str = "equations"
    closure: bool = True

    def __post_init__(self) -> None:
        def bad(msg: str) -> None:
            raise ParamError(msg)

        if not isinstance(self.convention, str):
            bad(f"convention must be one of {', '.join(CONVENTIONS)}, got {self.convention!r}")
        for name in ("alpha", "beta", "eps", "kappa0", "C"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                bad(f"{name} must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
        for name in ("alpha", "beta", "kappa0"):
            v = getattr(self, name)
            top = MAX_BETA if name == "beta" else MAX_MAGNITUDE
            if abs(v) > top:
                bad(
                    f"{name}={v:g} is beyond the supported range |{name}| <= {top:g} "
                    "(the energy's terms would differ by more than double precision resolves)"
                )
        if self.eps <= 0:
            bad(f"eps must be > 0, got {self.eps:g}")
        if not 0.0 < self.C < 1.0:
            bad(f"C must lie in (0, 1), got {self.C:g}")
        # α = 0 leaves c free wherever κ can follow it, β = 0 leaves the parametrisation free:
        # both make every state degenerate (a continuum of minima), not a problem to solve
        if self.alpha <= 0:
            bad(f"alpha must be > 0, got {self.alpha:g}")
        if self.beta <= 0:
            bad(f"beta must be > 0, got {self.beta:g}")
        if isinstance(self.m, bool) or not isinstance(self.m, (int, float)) or int(self.m) != self.m or self.m == 0:
            bad(f"m (turning number) must be a non-zero integer, got {self.m!r}")
        object.__setattr__(self, "m", int(self.m))
        if (
            isinstance(self.nmode, bool)
            or not isinstance(self.nmode, (int, float))
            or int(self.nmode) != self.nmode
            or self.nmode < 3
        ):
            bad(f"nmode must be an integer >= 3, got {self.nmode!r}")
        object.__setattr__(self, "nmode", int(self.nmode))
        if self.nx is None:
            object.__setattr__(self, "nx", default_nx(self.nmode))
        if (
            isinstance(self.nx, bool)
            or not isinstance(self.nx, (int, float))
            or int(self.nx) != self.nx
            or self.nx < 2 * self.nmode + 2
        ):
            bad(f"nx must be an integer >= 2*nmode+2 = {2 * self.nmode + 2} for nmode={self.nmode}, got {self.nx!r}")
        object.__setattr__(self, "nx", int(self.nx))
        if self.convention not in CONVENTIONS:
            bad(f"convention must be one of {', '.join(CONVENTIONS)}, got {self.convention!r}")
        if not isinstance(self.closure, (bool, np.bool_)):
            bad(f"closure must be true or false, got {self.closure!r}")
        object.__setattr__(self, "closure", bool(self.closure))

    # -- derived -------------------------------------------------------------------
    @property
    def bend_factor(self) -> float:
        """Prefactor f_b of ∫(κ−κ0c)²h dσ: ½ ('equations', eq. bend) or 1 ('table')."""
        return 0.5 if self.convention == "equations" else 1.0

    @property
    def metric_factor(self) -> float:
        """Prefactor f_m of ∫(h−1)² dσ: β/2 ('equations', eq. E_metric) or β ('table')."""
        return 0.5 * self.beta if self.convention == "equations" else self.beta

    @property
    def dealiased(self) -> bool:
        """nx ≥ 3·N_mode (the 3/2 rule on the 2·N_mode-wide spectrum): products of two fields are
        integrated without aliasing.  Below it the discrete problem can break the σ-shift
        symmetry visibly (solutions are then flagged ``aliased``)."""
        return self.nx >= 3 * self.nmode

    @property
    def n_constraints(self) -> int:
        """Number of equality constraints: 4 with closure, 2 without."""
        return 4 if self.closure else 2

    @property
    def n_coef(self) -> int:
        """Coefficients per field, 2·N_mode + 1."""
        return 2 * self.nmode + 1

    def with_(self, **changes) -> Params:
        """A copy with some fields changed (validated again); pass nx=None for 4·nmode.

        Parameters
        ----------
        **changes
            Field values.

        Returns
        -------
        Params
        """
        return replace(self, **changes)

    def to_dict(self) -> dict:
        """All fields as a plain dict (``from_dict`` inverts it).

        Returns
        -------
        dict
        """
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> Params:
        """Params from a dict of fields; unknown keys raise ``ParamError``.

        Parameters
        ----------
        d : dict
            Field values.

        Returns
        -------
        Params
        """
        names = {f.name for f in fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ParamError(f"unknown parameter(s): {', '.join(sorted(unknown))}")
        return cls(**d)
