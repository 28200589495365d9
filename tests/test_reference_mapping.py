"""Tests of the DLS pseudo-inverse and its derivatives, the mapping (5.1)/(5.3) and (5.6)."""

from __future__ import annotations

from math import comb

import numpy as np
import pytest

from seds_drake.control import reference_mapping as rm
from seds_drake.control.reference_mapping import (
    dls_pseudo_inverse,
    dls_pseudo_inverse_derivatives,
    map_cartesian_references,
    null_space_pd,
    null_space_projector_derivatives,
)
from seds_drake.kernels import KERNELS


class TrigMatrix:
    """A smooth matrix-valued signal A(t) = sum_k C_k cos(w_k t + p_k) with exact derivatives."""

    def __init__(self, shape, rng, offset_scale=1.0, n_terms=3):
        self.offset = offset_scale * rng.standard_normal(shape)
        self.C = [0.4 * rng.standard_normal(shape) for _ in range(n_terms)]
        self.w = rng.uniform(0.5, 3.0, size=n_terms)
        self.p = rng.uniform(0, 2 * np.pi, size=n_terms)

    def __call__(self, t, order=0):
        out = self.offset.copy() if order == 0 else np.zeros_like(self.offset)
        for C, w, p in zip(self.C, self.w, self.p, strict=True):
            out = out + C * w**order * np.cos(w * t + p + order * np.pi / 2)
        return out

    def derivatives(self, t, count):
        return [self(t, k) for k in range(count)]


@pytest.fixture(params=[(3, 5), (6, 7), (3, 7)], ids=["3x5", "6x7", "3x7"])
def signals(request):
    m, n = request.param
    rng = np.random.default_rng(m * 10 + n)
    J = TrigMatrix((m, n), rng)
    x = TrigMatrix((m,), rng, offset_scale=0.3)
    null = TrigMatrix((n,), rng, offset_scale=0.3)
    return J, x, null


def _central(f, t, h):
    return (f(t + h) - f(t - h)) / (2 * h)


def test_dls_pinv_matches_definition_and_pinv():
    rng = np.random.default_rng(0)
    J = rng.standard_normal((3, 5))
    eps = 1e-4
    expected = J.T @ np.linalg.solve(J @ J.T + eps * np.eye(3), np.eye(3))
    np.testing.assert_allclose(dls_pseudo_inverse(J, eps), expected, rtol=1e-12, atol=1e-14)
    # With a vanishing damping the DLS inverse tends to the Moore-Penrose inverse (SVD based).
    np.testing.assert_allclose(dls_pseudo_inverse(J, 1e-14), np.linalg.pinv(J), atol=1e-10)
    # And the damping error is of the order eps / sigma_min^2.
    s_min = np.linalg.svd(J, compute_uv=False).min()
    err = np.abs(J @ dls_pseudo_inverse(J, eps) - np.eye(3)).max()
    assert err <= eps / s_min**2


def test_pinv_derivatives_against_finite_differences(signals):
    J, _, _ = signals
    t, h = 0.37, 1e-5
    P = dls_pseudo_inverse_derivatives(J.derivatives(t, 4))
    for k in range(1, 4):
        fd = _central(
            lambda s, k=k: dls_pseudo_inverse_derivatives(J.derivatives(s, 4))[k - 1], t, h
        )
        np.testing.assert_allclose(P[k], fd, atol=1e-6 * max(1.0, np.abs(P[k]).max()))


def test_pinv_derivatives_match_thesis_printed_form(signals):
    """(5.4a), (5.4b), (5.5a), (5.5b) as printed, a second implementation."""
    J, _, _ = signals
    J0, J1, J2 = J.derivatives(0.8, 3)
    eps = 1e-4
    Zi = np.linalg.inv(J0 @ J0.T + eps * np.eye(J0.shape[0]))
    S1 = J1 @ J0.T + J0 @ J1.T
    dZi = -Zi @ S1 @ Zi
    ddZi = -dZi @ S1 @ Zi - Zi @ (J2 @ J0.T + 2 * J1 @ J1.T + J0 @ J2.T) @ Zi - Zi @ S1 @ dZi
    P = dls_pseudo_inverse_derivatives([J0, J1, J2], eps)
    np.testing.assert_allclose(P[1], J1.T @ Zi + J0.T @ dZi, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(
        P[2], J2.T @ Zi + 2 * J1.T @ dZi + J0.T @ ddZi, rtol=1e-10, atol=1e-12
    )


def test_projector_derivatives_against_finite_differences_and_thesis(signals):
    J, _, _ = signals
    t, h = -0.4, 1e-5
    N = null_space_projector_derivatives(J.derivatives(t, 4))
    for k in range(1, 4):
        fd = _central(
            lambda s, k=k: null_space_projector_derivatives(J.derivatives(s, 4))[k - 1], t, h
        )
        np.testing.assert_allclose(N[k], fd, atol=1e-6 * max(1.0, np.abs(N[k]).max()))
    # The printed (5.3b)/(5.3c) coefficients:
    # -(J# J' + J#' J) and -(J#' J' + J# J'' + J#'' J + J#' J').
    Jd = J.derivatives(t, 3)
    P = dls_pseudo_inverse_derivatives(Jd)
    np.testing.assert_allclose(N[1], -(P[0] @ Jd[1] + P[1] @ Jd[0]), atol=1e-12)
    np.testing.assert_allclose(
        N[2], -(P[1] @ Jd[1] + P[0] @ Jd[2] + P[2] @ Jd[0] + P[1] @ Jd[1]), atol=1e-12
    )


def test_derivative_form_is_the_time_derivative_of_the_velocity_reference(signals):
    J, x, null = signals
    t, h = 0.2, 1e-5

    def refs(s):
        return map_cartesian_references(
            J.derivatives(s, 4), x.derivatives(s, 4), null.derivatives(s, 4), form="derivative"
        )

    out = refs(t)
    for k in range(1, 4):
        fd = _central(lambda s, k=k: refs(s)[k - 1], t, h)
        np.testing.assert_allclose(out[k], fd, atol=1e-6 * max(1.0, np.abs(out[k]).max()))


@pytest.mark.parametrize("form", ["thesis", "derivative"])
@pytest.mark.parametrize("with_null", [False, True])
def test_mapping_reproduces_cartesian_references(signals, form, with_null):
    """J q'_ref = x', J q''_ref + J' q'_ref = x'', ... up to snap, to the DLS tolerance."""
    J, x, null = signals
    for t in (0.0, 0.9, 2.3):
        Jd, xd = J.derivatives(t, 4), x.derivatives(t, 4)
        s_min = np.linalg.svd(Jd[0], compute_uv=False).min()
        for eps, tol in ((1e-12, 1e-7), (1e-4, None)):
            out = map_cartesian_references(
                Jd, xd, null.derivatives(t, 4) if with_null else None, eps, form
            )
            for k in range(4):
                recon = sum(comb(k, m) * Jd[m] @ out[k - m] for m in range(k + 1))
                scale = max(1.0, np.abs(xd[k]).max(), max(np.abs(o).max() for o in out))
                # DLS error bound: relative eps / sigma_min^2, times a few for the derivative chain.
                bound = tol if tol is not None else 50 * eps / s_min**2
                assert np.abs(recon - xd[k]).max() <= bound * scale, (t, eps, k)


def test_thesis_and_derivative_forms_differ_only_in_the_null_space(signals):
    J, x, _ = signals
    Jd, xd = J.derivatives(0.5, 2), x.derivatives(0.5, 2)
    a = map_cartesian_references(Jd, xd, epsilon=1e-12, form="thesis")
    b = map_cartesian_references(Jd, xd, epsilon=1e-12, form="derivative")
    np.testing.assert_allclose(a[0], b[0], atol=1e-12)
    assert np.abs(a[1] - b[1]).max() > 1e-3  # redundant arm: the forms really differ
    np.testing.assert_allclose(Jd[0] @ (a[1] - b[1]), 0.0, atol=1e-8)
    # The difference is the null-space component (I - J# J) J'^T Z^-1 x' of J#' x'.
    P = dls_pseudo_inverse(Jd[0], 1e-12)
    Zi = np.linalg.inv(Jd[0] @ Jd[0].T)
    np.testing.assert_allclose(
        b[1] - a[1], (np.eye(P.shape[0]) - P @ Jd[0]) @ Jd[1].T @ Zi @ xd[0], atol=1e-8
    )


def test_singular_stretched_jacobian_stays_bounded():
    # A planar 3-link arm fully stretched along x: the x row of J vanishes, rank 1.
    lengths = np.array([0.3, 0.3, 0.1])
    tails = np.cumsum(lengths[::-1])[::-1]
    J = np.vstack([np.zeros(3), tails, np.zeros(3)])  # rows x, y, z at q = 0
    J_dot = np.vstack([-tails * 1.0, np.zeros(3), np.zeros(3)])  # moving with q' = (1, 0, 0)
    eps = 1e-4
    P = dls_pseudo_inverse_derivatives([J, J_dot, J_dot, J_dot], eps)
    assert all(np.all(np.isfinite(p)) for p in P)
    # The DLS inverse's singular values are s / (s^2 + eps) <= 1 / (2 sqrt(eps)).
    assert np.linalg.norm(P[0], 2) <= 1 / (2 * np.sqrt(eps)) + 1e-9
    x = [np.array([0.5, 0.1, 0.0])] * 4  # pushes along the singular direction
    out = map_cartesian_references([J, J_dot, J_dot, J_dot], x, [np.ones(3)] * 4, eps)
    assert all(np.all(np.isfinite(o)) for o in out)
    assert max(np.abs(o).max() for o in out) < 1e9


def test_null_space_pd_closed_form_and_derivatives():
    rng = np.random.default_rng(3)
    n = 5
    K = np.array([5.0, 5, 5, 5, 2])
    D = np.array([1.0, 1, 1, 1, 0.1])
    q_nom = np.deg2rad([0, 30, 0, 30, 0])
    q = TrigMatrix((n,), rng)
    t, h = 0.6, 1e-5
    out = null_space_pd(*q.derivatives(t, 4), K, D, q_nom, q_ddddot=q(t, 4))
    np.testing.assert_allclose(out[0], K * (q_nom - q(t)) - D * q(t, 1), rtol=1e-14)
    for k in range(1, 4):
        fd = _central(
            lambda s, k=k: null_space_pd(*q.derivatives(s, 4), K, D, q_nom, q_ddddot=q(s, 4))[
                k - 1
            ],
            t,
            h,
        )
        np.testing.assert_allclose(out[k], fd, atol=1e-7)
    # Without a measured snap the last order uses q'''' = 0; full matrices are accepted too.
    out0 = null_space_pd(*q.derivatives(t, 4), np.diag(K), np.diag(D), q_nom)
    np.testing.assert_allclose(out0[3], -K * q(t, 3), rtol=1e-14)


def test_bad_input_is_rejected():
    J = np.ones((3, 5))
    x = [np.zeros(3)]
    with pytest.raises(ValueError, match="epsilon"):
        dls_pseudo_inverse(J, 0.0)
    with pytest.raises(ValueError, match="epsilon"):
        dls_pseudo_inverse(J, np.nan)
    with pytest.raises(ValueError, match="NaN"):
        dls_pseudo_inverse(np.full((3, 5), np.nan))
    with pytest.raises(ValueError, match="shape"):
        dls_pseudo_inverse_derivatives([J, np.ones((3, 4))])
    with pytest.raises(ValueError, match="form"):
        map_cartesian_references([J], x, form="fancy")
    with pytest.raises(ValueError, match=r"cartesian\[0\]"):
        map_cartesian_references([J], [np.zeros(6)])
    with pytest.raises(ValueError, match="Jacobian derivatives"):
        map_cartesian_references([J], [np.zeros(3)] * 2)
    with pytest.raises(ValueError, match="null"):
        map_cartesian_references([J], x, [np.zeros(4)])
    with pytest.raises(ValueError, match="NaN"):
        map_cartesian_references([J], [np.array([0, np.inf, 0])])
    z = np.zeros(5)
    with pytest.raises(ValueError, match="K_null"):
        null_space_pd(z, z, z, z, np.ones(4), np.ones(5), z)
    with pytest.raises(ValueError, match="q_dot"):
        null_space_pd(z, np.full(5, np.nan), z, z, np.ones(5), np.ones(5), z)
    with pytest.raises(ValueError, match="q_nominal"):
        null_space_pd(z, z, z, z, np.ones(5), np.ones(5), np.zeros(7))


@pytest.mark.parametrize("form", ["thesis", "derivative"])
def test_compiled_kernels_match_numpy_reference(signals, form):
    J, x, null = signals
    for t in (0.1, 1.7):
        for order in range(1, 5):
            Jd, xd, nd = (
                J.derivatives(t, order),
                x.derivatives(t, order),
                null.derivatives(t, order),
            )
            for eps in (1e-4, 1e-10):
                P, P_ref = rm._pinv_derivatives(Jd, eps), rm._pinv_derivatives_numpy(Jd, eps)
                for a, b in zip(P, P_ref, strict=True):
                    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1, np.abs(b).max()))
                for with_null in (None, nd):
                    out = rm._map(Jd, xd, with_null, eps, form)
                    ref = rm._map_numpy(Jd, xd, with_null, eps, form)
                    scale = max(1.0, max(np.abs(r).max() for r in ref))
                    for a, b in zip(out, ref, strict=True):
                        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * scale)


def test_kernel_rows_offset_and_uncompiled_source():
    """The kernels' loops run as plain Python, on task rows picked out of a 6-row stack."""
    rng = np.random.default_rng(7)
    J6 = rng.standard_normal((4, 6, 5))
    x, null = rng.standard_normal((4, 3)), rng.standard_normal((4, 5))
    for derivative in (False, True):
        ref = rm._map_numpy(
            list(J6[:, 3:]), list(x), list(null), 1e-4, "derivative" if derivative else "thesis"
        )
        got = KERNELS["mapping.map_references"].python(
            J6, 3, x, null, True, 1e-4, derivative, rm._BINOM, np.ones(5), False
        )
        np.testing.assert_allclose(got, np.array(ref), rtol=0, atol=1e-12)
    P = KERNELS["mapping.dls_inverse_derivatives"].python(J6, 3, 3, 4, 1e-4, rm._BINOM)
    np.testing.assert_allclose(
        P, np.array(rm._pinv_derivatives_numpy(list(J6[:, 3:]), 1e-4)), atol=1e-12
    )


def test_weighted_inverse_is_the_weighted_least_squares_minimiser():
    rng = np.random.default_rng(3)
    J = rng.standard_normal((3, 5))
    w = np.array([1.0, 0.5, 0.1, 1.0, 0.01])
    eps = 1e-4
    # argmin |J q' - x'|^2 + eps q'^T W^-1 q' = (J^T J + eps W^-1)^-1 J^T (normal equations).
    expected = np.linalg.solve(J.T @ J + eps * np.diag(1 / w), J.T)
    G = rm.weighted_dls_inverse(J, w, eps)
    np.testing.assert_allclose(G, expected, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(
        rm.weighted_dls_inverse(J, np.ones(5), eps), dls_pseudo_inverse(J, eps)
    )
    # The light joint moves much less, the task is kept.
    x = rng.standard_normal(3)
    assert abs((G @ x)[4]) < 0.2 * abs((dls_pseudo_inverse(J, eps) @ x)[4])
    np.testing.assert_allclose(J @ G @ x, x, atol=1e-3 * np.abs(x).max())
    with pytest.raises(ValueError, match=r"weights must lie in \(0, 1\]"):
        rm.weighted_dls_inverse(J, np.r_[w[:4], 0.0])
    with pytest.raises(ValueError, match="weights must have shape"):
        rm.weighted_dls_inverse(J, w[:4])


def test_joint_limit_weights_closed_form_and_smoothness():
    lower, upper = np.full(4, -1.0), np.full(4, 1.0)
    buffer, floor = 0.2, 0.01
    q = np.array([0.0, 0.9, 1.05, -0.85])
    s = 0.75**2 * (3 - 2 * 0.75)  # smoothstep at 0.15 / 0.2
    np.testing.assert_allclose(
        rm.joint_limit_weights(q, lower, upper, buffer, floor),
        [1.0, floor + (1 - floor) * 0.5, floor, floor + (1 - floor) * s],
    )
    # C^1: the slope vanishes at both ends of the zone.
    h = 1e-6
    for edge in (upper - buffer, upper):
        slope = (
            rm.joint_limit_weights(edge + h, lower, upper, buffer, floor)
            - rm.joint_limit_weights(edge - h, lower, upper, buffer, floor)
        ) / (2 * h)
        np.testing.assert_allclose(slope, 0.0, atol=1e-4)
    for bad in ({"buffer": 0.0}, {"floor": 0.0}, {"floor": 1.5}):
        args = {"buffer": buffer, "floor": floor, **bad}
        with pytest.raises(ValueError, match=next(iter(bad))):
            rm.joint_limit_weights(q, lower, upper, **args)


@pytest.mark.parametrize("form", ["thesis", "derivative"])
def test_weighted_null_space_projection(signals, form):
    J, x, null = signals
    n = J(0.0).shape[1]
    weights = np.linspace(0.05, 1.0, n)
    t = 0.4
    Jd, xd, nd = J.derivatives(t, 4), x.derivatives(t, 4), null.derivatives(t, 4)
    ref = rm._map_numpy(Jd, xd, nd, 1e-4, form, weights)
    out = rm._map(Jd, xd, nd, 1e-4, form, weights)
    scale = max(1.0, max(np.abs(r).max() for r in ref))
    for a, b in zip(out, ref, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-11 * scale)
    # Task part unchanged; null part d^k/dt^k (N_W q'_null) with N_W = I - S (J S)# J,
    # S = W^1/2 held constant, built here from the public DLS derivatives of J S.
    task = map_cartesian_references(Jd, xd, None, 1e-4, form)
    root = np.sqrt(weights)
    P = [root[:, None] * Pk for Pk in dls_pseudo_inverse_derivatives([Jk * root for Jk in Jd])]
    N = [np.eye(n) - P[0] @ Jd[0]] + [
        -sum(comb(k, l) * P[l] @ Jd[k - l] for l in range(k + 1)) for k in range(1, 4)
    ]
    for k in range(4):
        expected = task[k] + sum(comb(k, m) * N[m] @ nd[k - m] for m in range(k + 1))
        np.testing.assert_allclose(ref[k], expected, atol=1e-9 * max(1.0, np.abs(expected).max()))
    # The weighted projection still maps into the null space: J q' = x' (small eps).
    q1 = map_cartesian_references(Jd, xd, nd, 1e-10, form, weights)[0]
    np.testing.assert_allclose(Jd[0] @ q1, xd[0], atol=1e-5)
    # A low-weight joint gets its own null-space motion, nearly unmixed.
    assert abs((N[0] @ nd[0])[0] - nd[0][0]) < abs(
        ((np.eye(n) - dls_pseudo_inverse(Jd[0]) @ Jd[0]) @ nd[0])[0] - nd[0][0]
    )
