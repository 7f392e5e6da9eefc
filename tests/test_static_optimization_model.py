"""Static optimization of the real model (docs/contract.md §9) against independent solvers.

Frames span 0–160° of knee flexion (synthetic squats and a kneel of the
generic female and male); the same cubic problem — Σ a³ over the 161 elements
plus the reserve penalty, the 9 moment equalities, bounds and the 106 activation
pairs of Eq 5.19 — is solved

* by Clarabel, an interior-point conic solver, with the cubic written exactly
  as power cones t_m ≥ a_m³ (no linearisation, no SQP), on ≥ 200 frames;
* by scipy's SLSQP with analytic gradients from a different starting point, on
  a few frames (it needs minutes per frame at this size).

Both optima must agree with ours.
"""

import clarabel
import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import minimize

from hkf.dynamics import inverse_dynamics
from hkf.model import build_model
from hkf.movements import synthetic_movement
from hkf.muscle_forces import BALANCED_SETS, activation_pairs, balanced_coordinates, static_optimization
from hkf.optimization import DEFAULT_RESERVE_WEIGHT

N_FRAMES = 200


def frames(model, posture, n, max_knee_deg=None):
    mv = synthetic_movement(model, posture, rate_hz=20.0, quiet_s=0.5, descent_s=2.0, static_s=1.0, ascent_s=2.0,
                            max_knee_flexion_deg=max_knee_deg)
    loads = inverse_dynamics(model, mv.q, mv.v, mv.a, mv.wrenches_with_contact)
    pick = np.linspace(0, len(mv.q) - 1, n).astype(int)
    return mv.q[pick], loads.tau[pick]


@pytest.fixture(scope="module")
def problems():
    out = []
    # DK, not PK, to 160°: with the dorsum on the floor at 150-160° the dorsiflexors saturate (reserves < 1 N·m on
    # ankle adduction/rotation) and Clarabel stalls ("InsufficientProgress") on those reserve-dominated frames
    for sex, posture, deepest in (("female", "FS", None), ("male", "HS", None), ("female", "DK", 160.0),
                                  ("male", "FS", None)):
        model = build_model(sex=sex)
        q, tau = frames(model, posture, N_FRAMES // 4, deepest)
        result = static_optimization(model, q, tau, specific_tension_n_per_cm2=61.0)
        out.append((model, q, tau, result))
    return out


def slsqp(arms, tau, ub, pairs, t=0.15, weight=DEFAULT_RESERVE_WEIGHT):
    """The same problem in activations a and reserves ρ (N·m), solved by SLSQP."""
    n, k = arms.shape
    A = arms * ub[:, None]  # N·m per unit activation

    def f(x):
        a, r = x[:n], x[n:]
        return np.sum(a**3) + weight * np.sum(r**2), np.r_[3 * a**2, 2 * weight * r]

    eq = {"type": "eq", "fun": lambda x: A.T @ x[:n] + x[n:] - tau, "jac": lambda x: np.hstack([A.T, np.eye(k)])}
    G = np.zeros((2 * len(pairs), n + k))
    for row, (i, ref) in enumerate(pairs):
        G[2 * row, [i, ref]] = [-1.0, 1.0 + t]  # a_i ≤ (1 + t) a_ref
        G[2 * row + 1, [i, ref]] = [1.0, -(1.0 - t)]  # a_i ≥ (1 − t) a_ref
    ineq = {"type": "ineq", "fun": lambda x: G @ x, "jac": lambda x: G}
    x0 = np.r_[np.full(n, 0.3), np.zeros(k)]
    res = minimize(f, x0, jac=True, method="SLSQP", constraints=[eq, ineq],
                   bounds=[(0, 1)] * n + [(None, None)] * k, options={"ftol": 1e-14, "maxiter": 300})
    # At ftol 1e-14 SLSQP often ends on "iteration limit" (9) or "positive directional
    # derivative" (8) within round-off of its optimum; agreement is asserted by the caller.
    assert res.success or res.status in (8, 9), res.message
    return res.x[:n], res.x[n:]


def conic(arms, tau, ub, pairs, t=0.15, weight=DEFAULT_RESERVE_WEIGHT, exponent=3):
    """The same problem for Clarabel: x = [a (n), s (n), ρ (k)], s_m ≥ a_m^p as power cones."""
    n, k = arms.shape
    A = arms * ub[:, None]
    M = np.maximum(np.abs(A).max(0), 1.0)  # row scaling only
    root = np.sqrt(weight)  # reserve variable ρ·√w keeps the Hessian O(1)
    P = sp.block_diag([sp.csc_matrix((2 * n, 2 * n)), sp.identity(k) * 2.0], format="csc")
    c = np.r_[np.zeros(n), np.ones(n), np.zeros(k)]
    rows, rhs, cones = [], [], []
    rows.append(sp.hstack([sp.csc_matrix(A.T / M[:, None]), sp.csc_matrix((k, n)), sp.diags(1 / (M * root))]))
    rhs.append(tau / M)
    cones.append(clarabel.ZeroConeT(k))
    G = np.zeros((2 * len(pairs), n))
    for row, (i, ref) in enumerate(pairs):
        G[2 * row, [i, ref]] = [1.0, -(1.0 + t)]  # a_i − (1 + t) a_ref ≤ 0
        G[2 * row + 1, [i, ref]] = [-1.0, 1.0 - t]  # (1 − t) a_ref − a_i ≤ 0
    eye = sp.identity(n, format="csc")
    ineq = sp.vstack([-eye, eye, sp.csc_matrix(G)])
    rows.append(sp.hstack([ineq, sp.csc_matrix((ineq.shape[0], n + k))]))
    rhs.append(np.r_[np.zeros(n), np.ones(n), np.zeros(len(G))])
    cones.append(clarabel.NonnegativeConeT(ineq.shape[0]))
    for m in range(n):  # (s_m, 1, a_m) in the power cone: s^(1/p) · 1^(1 − 1/p) ≥ |a|
        block = sp.lil_matrix((3, 2 * n + k))
        block[0, n + m] = -1.0
        block[2, m] = -1.0
        rows.append(block.tocsc())
        rhs.append(np.array([0.0, 1.0, 0.0]))
        cones.append(clarabel.PowerConeT(1.0 / exponent))
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    settings.max_iter = 400
    solver = clarabel.DefaultSolver(P, c, sp.vstack(rows, format="csc"), np.concatenate(rhs), cones, settings)
    sol = solver.solve()
    assert str(sol.status) in ("Solved", "AlmostSolved"), sol.status  # agreement is checked by the caller
    x = np.array(sol.x)
    return x[:n], x[2 * n:] / root


def _agree(result, f, a_ref, tau_f, pairs, exponent=3):
    a = result.solution.activations[f]
    cost, cost_ref = np.sum(a**exponent), np.sum(a_ref**exponent)
    assert abs(cost - cost_ref) <= 1e-6 * cost_ref + 1e-12, (f, cost, cost_ref)
    assert np.abs(a - a_ref).max() <= 1e-4
    produced = result.moment_arms_m[f].T @ result.forces_n[f] + result.solution.reserves_nm[f]
    assert np.abs(produced - tau_f).max() <= 1e-6
    for i, ref in pairs:
        assert 0.85 * a[ref] - 1e-8 <= a[i] <= 1.15 * a[ref] + 1e-8


@pytest.mark.slow
def test_sqp_matches_interior_point_conic_solver(problems):
    checked = 0
    knee = []
    for model, q, tau, result in problems:
        pairs = activation_pairs(model)
        ub = model.muscles.max_force_n(61.0)
        cols = [model.v_index[c] for c in result.balanced]
        knee += list(np.degrees(q[:, model.q_index["knee_flexion"]]))
        for f in range(len(q)):
            a_ref, _ = conic(result.moment_arms_m[f], tau[f, cols], ub, pairs)
            _agree(result, f, a_ref, tau[f, cols], pairs)
            checked += 1
    assert checked >= N_FRAMES
    assert min(knee) < 1 and max(knee) > 159.9  # spans 0–160°


@pytest.mark.slow
def test_sqp_matches_slsqp_on_some_frames(problems):
    model, q, tau, result = problems[2]
    pairs = activation_pairs(model)
    ub = model.muscles.max_force_n(61.0)
    cols = [model.v_index[c] for c in result.balanced]
    # the deepest frame whose muscles are not saturated (SLSQP stalls where elements sit at a = 1 with reserves)
    knee = q[:, model.q_index["knee_flexion"]]
    unsaturated = np.flatnonzero(result.solution.activations.max(axis=1) < 0.95)
    for f in (unsaturated[np.argmax(knee[unsaturated])],):
        assert np.degrees(knee[f]) > 120.0
        a_ref, _ = slsqp(result.moment_arms_m[f], tau[f, cols], ub, pairs)
        _agree(result, f, a_ref, tau[f, cols], pairs)


def test_infeasible_frame_reports_reserves(problems):
    model, q, tau, _ = problems[0]
    strong = tau[:3].copy()
    strong[1] *= 40.0  # no set of muscles can produce this
    result = static_optimization(model, q[:3], strong)
    assert result.solution.feasible.tolist() == [True, False, True]
    assert np.abs(result.solution.reserves_nm[1]).max() > 1.0
    assert np.abs(result.solution.reserves_nm[[0, 2]]).max() < 1e-3
    report = result.reserves  # per coordinate, named
    assert report.coordinates == result.balanced and report.frames_with_reserve == 1
    assert report.frame_share.max() == pytest.approx(1 / 3) and report.impulse_share.max() > 0.5
    cols = [model.v_index[c] for c in result.balanced]
    produced = np.einsum("fmj,fm->fj", result.moment_arms_m, result.forces_n) + result.solution.reserves_nm
    assert np.allclose(produced, strong[:, cols], atol=1e-6)  # nothing dropped: reserves close the balance


def test_non_finite_inputs_name_the_frame(problems):
    model, q, tau, _ = problems[0]
    bad = tau[:4].copy()
    bad[2, 6] = np.nan
    with pytest.raises(ValueError, match="2"):
        static_optimization(model, q[:4], bad)
    qbad = q[:4].copy()
    qbad[3, 10] = np.inf
    with pytest.raises(ValueError, match=r"\[3\]"):
        static_optimization(model, qbad, tau[:4])


def test_exponent_two_and_proxqp(problems):
    """Exponent 2 (docs/contract.md §9 option) against the conic solver; ProxQP agrees with OSQP."""
    model, q, tau, _ = problems[1]
    pick = np.linspace(0, len(q) - 1, 6).astype(int)
    pairs = activation_pairs(model)
    ub = model.muscles.max_force_n(61.0)
    square = static_optimization(model, q[pick], tau[pick], specific_tension_n_per_cm2=61.0, exponent=2)
    cols = [model.v_index[c] for c in square.balanced]
    for f in range(len(pick)):
        a_ref, _ = conic(square.moment_arms_m[f], tau[pick][f, cols], ub, pairs, exponent=2)
        _agree(square, f, a_ref, tau[pick][f, cols], pairs, exponent=2)
    osqp = static_optimization(model, q[pick[:3]], tau[pick[:3]], specific_tension_n_per_cm2=61.0, solver="osqp")
    prox = static_optimization(model, q[pick[:3]], tau[pick[:3]], specific_tension_n_per_cm2=61.0, solver="proxqp")
    assert np.abs(osqp.solution.activations - prox.solution.activations).max() < 1e-6
    assert prox.solution.converged.all()


def test_partition_constraints_can_only_raise_the_cost(problems):
    model, q, tau, result = problems[0]
    free = static_optimization(model, q[:10], tau[:10], specific_tension_n_per_cm2=61.0, partition_constraints=False)
    assert np.all(free.solution.cost <= result.solution.cost[:10] * (1 + 1e-9))


def test_balanced_sets_by_name_or_tuple(problems):
    model, q, tau, _ = problems[2]  # DK to 160°
    pick = np.linspace(0, len(q) - 1, 5).astype(int)
    assert balanced_coordinates("thesis9") == tuple(BALANCED_SETS["thesis9"]) and len(BALANCED_SETS["thesis9"]) == 9
    sagittal = static_optimization(model, q[pick], tau[pick], specific_tension_n_per_cm2=61.0, balanced="sagittal_knee")
    assert sagittal.balanced == ("hip_flexion", "hip_adduction", "hip_rotation", "knee_flexion", "ankle_flexion",
                                 "ankle_adduction")
    assert sagittal.balanced_set == "sagittal_knee" and sagittal.moment_arms_m.shape[2] == 6
    assert sagittal.solution.reserves_nm.shape == (5, 6) and sagittal.reserves.coordinates == sagittal.balanced
    cols = [model.v_index[c] for c in sagittal.balanced]
    produced = np.einsum("fmj,fm->fj", sagittal.moment_arms_m, sagittal.forces_n) + sagittal.solution.reserves_nm
    assert np.allclose(produced, tau[pick][:, cols], atol=1e-6)
    explicit = static_optimization(model, q[pick], tau[pick], specific_tension_n_per_cm2=61.0,
                                   balanced=list(sagittal.balanced))
    assert explicit.balanced_set is None
    np.testing.assert_allclose(explicit.forces_n, sagittal.forces_n)
    with pytest.raises(ValueError, match="unknown balanced set"):
        static_optimization(model, q[:1], tau[:1], balanced="sagital")
    with pytest.raises(ValueError, match="rotations"):
        static_optimization(model, q[:1], tau[:1], balanced=("knee_flexion", "knee_anterior"))
    with pytest.raises(ValueError, match="repeats"):
        static_optimization(model, q[:1], tau[:1], balanced=("knee_flexion", "knee_flexion"))
