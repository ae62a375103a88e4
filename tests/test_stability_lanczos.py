"""The certificate's Lanczos path (``stability.lowest_spd``, ``kernels.lowest_eig_spd``) against
LAPACK's dense eigh: on matrices with a known spectrum, on the reduced Hessians of converged
states, and on the cases it must refuse (indefinite, a missed lowest eigenvalue, a cluster it
cannot separate, an eigenvalue too close to 0 to prove positive)."""

import numpy as np
import pytest
import scipy.linalg as sla

from loopsweep.core import Params, kernels
from loopsweep.core import stability as S
from loopsweep.core.problem import Problem
from loopsweep.core.solve import solve

pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba not available")

TABLE = dict(alpha=1024.0, C=0.43, convention="table")


def _spd(eigs, seed=0):
    """Q diag(eigs) Qᵀ with a random orthogonal Q: the spectrum is known exactly."""
    m = len(eigs)
    Q, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((m, m)))
    return np.ascontiguousarray((Q * np.asarray(eigs, float)) @ Q.T), Q


def _run(H, tol, start=None, steps=S.LANCZOS_STEPS):
    start = S._lanczos_start(H.shape[0]) if start is None else start
    return kernels.lowest_eig_spd(np.ascontiguousarray(H), start, steps, tol, tol)


def test_known_spectra_give_the_lowest_pair_and_a_proved_bound():
    for seed, lo in enumerate((2.4, 0.03, 1.0)):
        eigs = np.concatenate([[lo], np.linspace(2 * lo + 1, 1e4, 189)])  # scale 1e4, as at N_mode 32
        H, Q = _spd(eigs, seed)
        tol = 1e-9 * 1e4  # eig_tol at that scale
        code, theta, s, v, steps = _run(H, tol)
        assert code == 0 and steps <= S.LANCZOS_STEPS
        # Rayleigh quotient error ≤ ‖r‖²/gap ≤ tol²/gap ~ 1e-10, plus the ~1e-12 round-off of
        # forming H (m·ulp·‖H‖): 1e-9 is 10× above both, and 100× below tol
        assert abs(theta - lo) <= 1e-9
        assert s < lo <= theta + tol  # the proved interval holds the true λ₁
        assert abs(abs(v @ Q[:, 0]) - 1) <= 1e-10  # the eigenvector (λ₂/λ₁ ≥ 2: well separated)


def test_refusals():
    tol = 1e-5
    # indefinite: its Cholesky fails
    H, _ = _spd(np.concatenate([[-0.5], np.linspace(1, 1e4, 99)]))
    assert _run(H, tol)[0] == 1
    # a start with no component along the lowest eigenvector of a diagonal matrix: Lanczos stays
    # in its complement (exactly, for a diagonal H) and converges to λ₂; the Cholesky of H − sI
    # finds the missed λ₁ < s
    H = np.diag(np.concatenate([[1.0], np.linspace(3, 1e4, 99)]))
    start = np.ones(100)
    start[0] = 0.0
    code, theta, s, _, _ = _run(H, tol, start)
    assert code == 3 and theta == pytest.approx(3.0) and s > 1.0
    # 60 eigenvalues within 6 % above the lowest (of H⁻¹: a cluster at its top): no Ritz vector
    # within the realistic tolerance (1e-9 of the scale 1e4) in 32 steps
    H, _ = _spd(np.concatenate([1 + 1e-3 * np.arange(60), np.linspace(2, 1e4, 40)]))
    assert _run(H, tol)[0] == 2
    # λ₁ = 1e-6 with a margin of 1e-5: positive, but not provably so
    H, _ = _spd(np.concatenate([[1e-6], np.linspace(1, 1e4, 99)]))
    assert _run(H, tol)[0] == 4


def _reduced(prob, x):
    """The certificate's own Hr and tol, captured from one call."""
    seen = {}
    orig = S.lowest_spd

    def spy(Hr, tol):
        seen["Hr"], seen["tol"] = Hr.copy(), tol
        return orig(Hr, tol)

    S.lowest_spd = spy
    try:
        cert = S.certificate(prob, x)
    finally:
        S.lowest_spd = orig
    return cert, seen["Hr"], seen["tol"]


@pytest.mark.parametrize("seed", ["circle", "acorn", "peanut", "polygon"])
@pytest.mark.parametrize("nmode", [16, 32])
def test_certificate_of_converged_states_matches_eigh(seed, nmode, monkeypatch):
    p = Params(**TABLE, nmode=nmode)
    sol = solve(p, seed, estimate_error=False)
    assert sol.status == "converged" and sol.stable
    prob = Problem(p)
    cert, Hr, tol = _reduced(prob, sol.x)
    lam = sla.eigvalsh(Hr)
    # the dense reference: LAPACK's eigenvalues of the same Hr (accurate to m·ulp·‖Hr‖ ~ 1e-12
    # here); the Lanczos value is its Rayleigh quotient, within tol²/gap of λ₁ — 1e-11 of the
    # scale (1e-7 absolute at scale ~1e4) is 100× above both and 100× below tol
    assert abs(cert.min_eig - lam[0]) <= 1e-11 * cert.scale
    assert len(cert.eigs) == 1  # the Lanczos path (all four states are positive definite)
    monkeypatch.setattr(S, "lowest_spd", lambda Hr, tol: None)  # the dense path
    dense = S.certificate(prob, sol.x)
    assert dense.stable == cert.stable and len(dense.eigs) > 1
    assert abs(dense.min_eig - cert.min_eig) <= 1e-11 * cert.scale
    if lam[1] - lam[0] > 1e-6 * cert.scale:  # a simple lowest eigenvalue: the same direction
        assert abs(abs(dense.direction @ cert.direction) - 1) <= 1e-8


def test_saddle_takes_the_dense_path():
    p = Params(**TABLE, nmode=32)
    sol = solve(p, "polygon", max_escapes=0)  # the mirror-symmetric N = 6 stationary point
    cert, Hr, tol = _reduced(Problem(p), sol.x)
    assert S.lowest_spd(Hr, tol) is None and not cert.stable and len(cert.eigs) > 1
    assert cert.min_eig == pytest.approx(sla.eigvalsh(Hr)[0], abs=1e-11 * cert.scale)
