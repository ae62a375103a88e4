"""Deflation on a problem whose minima are known: κ0 = 0, large β.

With κ0 = 0 the coverage does not couple to the curvature, so (β large) the filament stays a
near-circle and c solves the 1-D Cahn–Hilliard problem on a ring with fixed mass.  Its
stationary states are the uniform state and the k-domain states (N = 2k interfaces); only the
uniform state (outside the spinodal, c = C/h ≈ 0.15 here) and the single domain (N = 2) are
minima — the k ≥ 2 domain states coarsen (saddles).  So deflation from the circle seed alone
must find exactly two minima, N = 0 and N = 2, and no copy (modulo shift and reversal) twice.
"""

from loopsweep.core.distance import distance
from loopsweep.core.multistart import deflated_search
from loopsweep.core.params import Params
from loopsweep.core.seeds import sharp_state
from loopsweep.core.solve import solve

P = Params(alpha=64.0, beta=80.0, eps=0.05, kappa0=0.0, C=0.15, nmode=16, nx=64)


def test_deflation_finds_the_known_minima_once():
    found = deflated_search(P, ["circle"])
    minima = [f.solution for f in found if f.new]
    assert sorted(m.info["N"] for m in minima) == [0, 2]
    # every state deflation reports as a minimum is certified like any other solve
    assert all(m.stable and m.result.success for m in minima)
    # no duplicate: the two are far apart modulo the symmetry group (‖x‖ ~ 1)
    nc = P.n_coef
    assert distance(minima[0].x, minima[1].x, nc) > 0.1
    # any further stable minimum a deflated solve converged to is one of the two
    for f in found:
        s = f.solution
        if s.result.success and s.stable and not f.new:
            assert min(distance(s.x, m.x, nc) for m in minima) < 1e-3
    # independent check: the N = 2 minimum is the one the plain solver finds from a sharp
    # one-domain profile, up to shift and reversal (1e-5: both are converged to KKT 1e-8)
    ref = solve(P, sharp_state(P, 1))
    assert ref.stable and ref.info["N"] == 2
    two = next(m for m in minima if m.info["N"] == 2)
    assert distance(two.x, ref.x, nc) < 1e-5
    assert abs(two.E - ref.E) <= 1e-9 * abs(ref.E)
