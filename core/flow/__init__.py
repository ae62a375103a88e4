"""Gradient-flow dynamics of the filament (paper eqs. evolution_gkc, vt_vn, P_stress; SPEC §7).

The semi-discrete flow is built so that it is *exactly* a gradient flow of the discrete energy
the minimiser uses (``energy.energy_grad``, convention included), on the minimiser's discrete
constraint manifold (``constraints.constraints``):

Kinematics.  A velocity field (v_t, v_n) and a coverage flux J, given on a de-aliased grid of
Mg ≥ 3/2·Nx points, change the state x = [ĥ, κ̂, ĉ] by (paper eqs. ht, gtkt, c_t)

    ∂t h = h(∂s v_t − κ v_n)
    ∂t κ = (∂s² + κ²) v_n + (∂s κ) v_t
    ∂t c = −c(∂s v_t − κ v_n) − ∂s J,                     ∂s = h⁻¹ ∂σ,

products taken pointwise on the grid, ∂σ spectral, the result projected onto the N_mode
retained modes: ẋ = K(x)·v, a linear map.  With these grid operations turning ∫κh dσ and mass
∫ch dσ are conserved *exactly* by any velocity (Σ w ∂σ(·) = 0 and the skew-symmetry of the
grid derivative); closure only up to truncation (paper App. D.2).

Forces.  They are the adjoint of the kinematics applied to the gradient of the discrete
energy: δE = ∇E·K v = ∫(F_t v_t + F_n v_n) ds + ∫ μ δc ds.  In terms of the band-limited
variational derivatives E_h, E_κ, E_c of the discrete energy (per dσ; coefficients of ∇E
divided by ∫φ_n² dσ) and μ = E_c/h,

    F_t = h⁻¹[ −∂σ E_h + (∂σκ) E_κ/h + ∂σ(c μ) ]
    F_n = −κ E_h + ∂s²(E_κ/h) + κ² E_κ/h + κ c μ .

In the continuum E_h = f_b u² + 2 f_m (h−1) + α W − (αε²/2) c_s², E_κ = 2 f_b u h,
μ = α μ_field − 2 f_b κ0 u (u = κ − κ0 c) and these reduce algebraically to the paper's
forces: −F_t = 2f_b κ0 c ∂s u + ∂s T, −F_n = −2f_b(∂s² u + ½κu²) + κ T with the line tension
T = 2 f_m (h−1) − α P, P = c μ_field − f + ε²(∂s c)²  (f_b = ½, f_m = β/2 in the
'equations' convention are exactly eqs. vt_vn; ``paper_velocities`` evaluates that literal
form and the tests compare the two).  The arrangement above is the one whose discrete chain
rule closes exactly, so dE/dt = −dissipation holds to round-off, not only to truncation.

Velocities (overdamped, ζ = 1):  v_t = −F_t,  v_n = −h^{-1/2} Φ_n (h^{1/2} F_n),
J = −M ∂s μ.  Φ_n is the optional low-pass filter on v_n (a positive Fourier multiplier, so
the dissipation stays a sum of squares); the optional filter Φ_P on the stress replaces P by
Φ_P P inside the forces exactly as the paper does — that one is *not* variational and adds an
explicit term that breaks the exact energy identity by the filtered part of P (off by
default; not needed for stability here).

Constraints.  ẋ = −𝓜(∇E − Jᵀλ) + f_P, with the mobility 𝓜 = K Q Kᵀ + s Π_N (Q the velocity
metric above, Π_N the orthogonal projector onto the four constraint normals, s a scale) and
λ fixed by J ẋ = 0.  Because K already conserves turning and mass exactly and closure to
truncation, the λ-terms only remove the truncation-level closure drift; a stationary point
(ẋ = 0) is exactly a KKT point of the minimiser (∇E = Jᵀλ), so ``solve``'s minima are
fixed points and the flow ends on them.

Time stepping (SPEC §7: the stiffness sits in the coupled fourth-order terms, so they are all
implicit).  Variable-step BDF2 (the paper's SBDF2 family, Wang & Ruuth 2008 coefficients),
semi-implicit: the mobility 𝓜 (all state-dependent coefficients of the kinematics, the
filters) is frozen at the second-order extrapolation x̃ — the explicit part — while the whole
variational derivative ∇E and the constraints are implicit:

    𝓜̃⁻¹ (a0 x_{n+1} + a1 x_n + a2 x_{n−1})/Δt + ∇E(x_{n+1}) − J(x_{n+1})ᵀλ = 𝓜̃⁻¹ f_P(x̃),
    g(x_{n+1}) = 0,

solved by Newton with the exact Hessian of the Lagrangian (the Jacobian of the whole
right-hand side with frozen mobility: 3·(2N_mode+1) + 4 unknowns, dense).  The BDF1 variant of
this step is the constrained minimising movement min E + |x − x_n|²_{𝓜̃⁻¹}/(2Δt), which cannot
raise E.  Step sizes are adaptive: a local-error estimate (BDF2 solution against the quadratic
extrapolation of the last three steps) and an energy check (a step that raises E beyond
round-off is retried as a BDF1 step, then halved).

The package, by concept: ``settings`` (FlowSettings), ``grid`` (the velocity grid: DynOps,
dyn_ops, Fields), ``forces`` (stress, energy_forces, paper_velocities), ``mobility`` (K(x), 𝓜,
the right-hand side rhs), ``stepper`` (one BDF step, coefficients, extrapolation, LTE factor)
and ``integrate`` (run_flow, FlowResult).  The starts (``start_state``, ``sharp_profile``)
live beside the minimiser's seeds in ``core/seeds.py`` and are re-exported here.
"""

import importlib

# name -> the module defining it (relative to this package), imported on first use (PEP 562):
# ``loopsweep.core.flow.settings`` (the CLI's help reads FlowSettings) must not load the integrator
_EXPORTS = {
    "AREA_REFUSAL": ".settings",
    "CTOL": ".stepper",
    "DynOps": ".grid",
    "ENERGY_SLACK": ".integrate",
    "FLOW_STOP_MESSAGES": "..result",
    "Fields": ".grid",
    "FlowResult": ".integrate",
    "FlowSettings": ".settings",
    "FlowStop": "..result",
    "MAX_REJECT_STREAK": ".integrate",
    "Mobility": ".mobility",
    "NEWTON_TOL": ".stepper",
    "PROFILES": "..seeds",
    "RHS": ".mobility",
    "SERIES": ".integrate",
    "START_SEEDS": "..seeds",
    "check_params": ".settings",
    "dyn": ".grid",
    "dyn_ops": ".grid",
    "energy_forces": ".forces",
    "paper_velocities": ".forces",
    "rhs": ".mobility",
    "run_flow": ".integrate",
    "sharp_profile": "..seeds",
    "sharp_state": "..seeds",
    "start_state": "..seeds",
    "stress": ".forces",
}


def __getattr__(name: str):
    """The exported ``name`` from its module, imported on first access (then a plain attribute)."""
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))


__all__ = [
    "AREA_REFUSAL",
    "CTOL",
    "DynOps",
    "ENERGY_SLACK",
    "FLOW_STOP_MESSAGES",
    "Fields",
    "FlowResult",
    "FlowSettings",
    "FlowStop",
    "MAX_REJECT_STREAK",
    "Mobility",
    "NEWTON_TOL",
    "PROFILES",
    "RHS",
    "SERIES",
    "START_SEEDS",
    "check_params",
    "dyn",
    "dyn_ops",
    "energy_forces",
    "paper_velocities",
    "rhs",
    "run_flow",
    "sharp_profile",
    "sharp_state",
    "start_state",
    "stress",
]
