"""Property tests of the SE(3) geometry: Lemma 1, Propositions 1 and 2, exp/log, adjoint."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gac_runtime.core import geometry as G

settings.register_profile("gac", max_examples=200, deadline=None)
settings.load_profile("gac")

finite = st.floats(-1.0, 1.0, allow_nan=False)
unit_axis = (
    st.tuples(finite, finite, finite)
    .map(np.array)
    .filter(lambda v: np.linalg.norm(v) > 1e-3)
    .map(lambda v: v / np.linalg.norm(v))
)
# angles spread over [0, pi], with extra weight right at and next to pi and 0
angle = st.one_of(
    st.floats(0.0, np.pi),
    st.floats(np.pi - 1e-3, np.pi),
    st.just(np.pi),
    st.floats(0.0, 1e-6),
)


@st.composite
def rotations(draw):
    return G.exp_so3(draw(unit_axis) * draw(angle))


@st.composite
def poses(draw):
    p = np.array(draw(st.tuples(*[st.floats(-2.0, 2.0, allow_nan=False)] * 3)))
    return G.make_pose(draw(rotations()), p)


gains3 = st.tuples(*[st.floats(1.0, 5000.0)] * 3).map(np.array)


@st.composite
def spd3(draw):
    Q = draw(rotations())
    return Q @ np.diag(draw(gains3)) @ Q.T


gain_any = st.one_of(gains3, spd3())


# ----------------------------------------------------------------------------- basic maps


@given(st.tuples(*[finite] * 6).map(np.array))
def test_hat_vee_roundtrip(xi):
    assert np.allclose(G.vee(G.hat(xi)), xi)
    assert np.allclose(G.vee(G.hat(xi[3:])), xi[3:])
    W = G.hat(xi[3:])
    assert np.allclose(W, -W.T)
    assert np.allclose(W @ xi[:3], np.cross(xi[3:], xi[:3]))


@given(poses())
def test_exp_log_roundtrip_pose(g):
    assert np.allclose(G.exp_se3(G.log_se3(g)), g, atol=1e-8)


@given(unit_axis, st.floats(0.0, np.pi - 1e-3), st.tuples(*[finite] * 3).map(np.array))
def test_log_exp_roundtrip_twist(axis, th, v):
    xi = np.concatenate((v, axis * th))
    assert np.allclose(G.log_se3(G.exp_se3(xi)), xi, atol=1e-7)


@given(poses())
def test_exp_log_agree_with_pinocchio(g):
    xi = G.log_se3(g)
    assert np.allclose(G.exp_se3(xi), pin.exp6(pin.Motion(xi)).homogeneous, atol=1e-8)
    # the log is unique away from pi; at pi both +/- axis are valid, so compare via exp
    assert np.allclose(pin.exp6(pin.log6(pin.SE3(g))).homogeneous, G.exp_se3(xi), atol=1e-8)


@given(poses())
def test_adjoint_matches_pinocchio_and_definition(g):
    Ad = G.adjoint(g)
    assert np.allclose(Ad, pin.SE3(g).action)
    # Ad_g xi^ = g xi^ g^-1
    xi = np.array([0.1, -0.2, 0.3, 0.4, -0.5, 0.6])
    assert np.allclose(G.hat(Ad @ xi), g @ G.hat(xi) @ G.se3_inverse(g))


@given(poses(), poses())
def test_adjoint_composition_and_inverse(g1, g2):
    assert np.allclose(G.adjoint(g1) @ G.adjoint(g2), G.adjoint(g1 @ g2), atol=1e-9)
    assert np.allclose(np.linalg.inv(G.adjoint(g1)), G.adjoint(G.se3_inverse(g1)), atol=1e-9)
    # the transpose identity used in Proposition 2
    assert np.allclose(np.linalg.inv(G.adjoint(g1).T), G.adjoint(G.se3_inverse(g1)).T, atol=1e-9)


@given(poses())
def test_se3_inverse(g):
    assert np.allclose(G.se3_inverse(g) @ g, np.eye(4))


# ----------------------------------------------------------------------------- error vectors


@given(poses(), poses())
def test_cev_matches_column_cross_products(g, g_d):
    R, R_d = g[:3, :3], g_d[:3, :3]
    expected = sum(np.cross(R_d[:, i], R[:, i]) for i in range(3))
    e = G.cev(g, g_d)
    assert np.allclose(e[3:], expected)
    assert np.allclose(e[:3], g[:3, 3] - g_d[:3, 3])


@given(poses())
def test_errors_vanish_at_goal(g):
    assert np.allclose(G.gcev(g, g), 0.0)
    assert np.allclose(G.cev(g, g), 0.0)
    assert np.allclose(G.elastic_wrench(g, g, [1.0, 2.0, 3.0], [4.0, 5.0, 6.0]), 0.0)


@given(poses(), unit_axis, st.floats(1e-4, 0.05))
def test_gcev_small_rotation_is_twice_the_body_angle(g_d, axis, th):
    """For R = R_d exp(th n^), e_R = 2 sin(th) n: the GCEV's rotation part is a body-frame quantity."""
    g = g_d.copy()
    g[:3, :3] = g_d[:3, :3] @ G.exp_so3(axis * th)
    assert np.allclose(G.gcev(g, g_d)[3:], 2.0 * np.sin(th) * axis, atol=1e-12)


@given(poses(), poses(), poses())
def test_lemma1_gcev_left_invariant(g, g_d, g_l):
    assert np.allclose(G.gcev(g_l @ g, g_l @ g_d), G.gcev(g, g_d), atol=1e-9)


@given(poses(), poses(), poses(), gain_any, gain_any)
def test_lemma1_elastic_wrench_left_invariant(g, g_d, g_l, Kp, KR):
    f = G.elastic_wrench(g, g_d, Kp, KR)
    f_l = G.elastic_wrench(g_l @ g, g_l @ g_d, Kp, KR)
    assert np.allclose(f_l, f, rtol=1e-9, atol=1e-8 * (1.0 + np.abs(f).max()))


@given(poses(), poses(), poses(), gain_any, gain_any)
def test_proposition1_goal_randomization_equals_start_randomization(g, g_d, g_l, Kp, KR):
    lhs = G.elastic_wrench(g, g_l @ g_d, Kp, KR)
    rhs = G.elastic_wrench(G.se3_inverse(g_l) @ g, g_d, Kp, KR)
    assert np.allclose(lhs, rhs, rtol=1e-9, atol=1e-8 * (1.0 + np.abs(lhs).max()))


@given(poses(), poses(), poses(), gain_any, gain_any)
def test_proposition2_spatial_wrench_is_equivariant(g, g_d, g_l, Kp, KR):
    def f_s(a, b):
        return G.adjoint(G.se3_inverse(a)).T @ G.elastic_wrench(a, b, Kp, KR)

    lhs = f_s(g_l @ g, g_l @ g_d)
    rhs = G.adjoint(G.se3_inverse(g_l)).T @ f_s(g, g_d)
    assert np.allclose(lhs, rhs, rtol=1e-8, atol=1e-7 * (1.0 + np.abs(rhs).max()))


def test_cev_is_not_left_invariant():
    """A demonstrated failure: the Cartesian error changes under a left transformation."""
    g_d = G.make_pose(np.eye(3), [0.5, 0.0, 0.3])
    g = G.make_pose(G.exp_so3([0.0, 0.1, 0.0]), [0.52, 0.01, 0.35])
    g_l = G.make_pose(G.exp_so3([np.pi / 6, 0.0, 0.0]), [0.1, -0.2, 0.05])
    e, e_l = G.cev(g, g_d), G.cev(g_l @ g, g_l @ g_d)
    assert np.linalg.norm(e_l - e) > 1e-2
    # it is left-*equivariant* under rotation instead: e_C rotates with R_l
    assert np.allclose(e_l[:3], g_l[:3, :3] @ e[:3])
    # and the Cartesian wrench is therefore not invariant either
    K = np.array([100, 100, 100, 10, 10, 10.0])
    assert np.linalg.norm(G.cartesian_wrench(g_l @ g, g_l @ g_d, K) - G.cartesian_wrench(g, g_d, K)) > 0.5
    # while the GCEV of the same pair is unchanged
    assert np.allclose(G.gcev(g_l @ g, g_l @ g_d), G.gcev(g, g_d))


@given(poses(), poses())
def test_velocity_error_zero_when_velocities_match(g, g_d):
    V_d_b = np.array([0.1, 0.0, -0.2, 0.3, 0.1, 0.0])
    V_b = G.adjoint(G.se3_inverse(g) @ g_d) @ V_d_b
    assert np.allclose(G.velocity_error(V_b, V_d_b, g, g_d), 0.0, atol=1e-9)
    # static goal: e_V is the body velocity itself
    assert np.allclose(G.velocity_error(V_b, np.zeros(6), g, g_d), V_b)


# ----------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "bad, words",
    [
        (np.eye(3), "4x4"),
        (np.full((4, 4), np.nan), "non-finite"),
        (np.diag([2.0, 1.0, 1.0, 1.0]), "orthonormal"),
        (np.diag([-1.0, 1.0, 1.0, 1.0]), "determinant"),
        (np.vstack([np.eye(4)[:3], [1.0, 0.0, 0.0, 1.0]]), "bottom row"),
    ],
)
def test_non_se3_input_raises_value_error(bad, words):
    for fn in (G.gcev, G.cev):
        with pytest.raises(ValueError, match=words):
            fn(bad, np.eye(4))
    with pytest.raises(ValueError, match="g_d"):
        G.gcev(np.eye(4), bad)
    with pytest.raises(ValueError, match=words):
        G.elastic_wrench(bad, np.eye(4), [1, 1, 1], [1, 1, 1])
    with pytest.raises(ValueError, match=words):
        G.adjoint(bad)
    with pytest.raises(ValueError, match=words):
        G.log_se3(bad)


@pytest.mark.parametrize(
    "Kp, words",
    [
        ([1.0, 2.0], "3-vector"),
        ([1.0, -2.0, 3.0], "> 0"),
        ([1.0, np.inf, 3.0], "non-finite"),
        ([[1, 2, 0], [0, 1, 0], [0, 0, 1]], "symmetric"),
        (-np.eye(3), "positive definite"),
    ],
)
def test_bad_gains_raise_value_error(Kp, words):
    with pytest.raises(ValueError, match="Kp: .*" + words):
        G.elastic_wrench(np.eye(4), np.eye(4), Kp, [1, 1, 1])


def test_bad_vectors_raise_value_error():
    with pytest.raises(ValueError, match="xi: expected a 6-vector"):
        G.exp_se3([1.0, 2.0])
    with pytest.raises(ValueError, match="V_b: contains non-finite"):
        G.velocity_error([np.nan] * 6, np.zeros(6), np.eye(4), np.eye(4))
    with pytest.raises(ValueError, match="K_C"):
        G.cartesian_wrench(np.eye(4), np.eye(4), [1.0, 2.0, 3.0])


@given(poses(), poses())
def test_gcev_translation_is_the_position_error_in_the_end_effector_frame(g, g_d):
    """e_G[:3] = R^T (p - p_d), pinned against an independent formula: the goal's position seen from the tool frame,
    negated, -(g^-1 g_d)[:3, 3] (issue 11: R_d^T (p - p_d) passed every test before)."""
    e = G.gcev(g, g_d)
    g_inv = np.linalg.inv(g)  # no se3_inverse: an independent route
    np.testing.assert_allclose(e[:3], -(g_inv @ g_d)[:3, 3], atol=1e-9)
    # and its rotational part, (R_d^T R - R^T R_d)^v, from the relative rotation R_e = R_d^T R alone
    R_e = g_d[:3, :3].T @ g[:3, :3]
    S = R_e - R_e.T
    np.testing.assert_allclose(e[3:], [S[2, 1], S[0, 2], S[1, 0]], atol=1e-12)


def test_gcev_translation_tells_the_two_frames_apart():
    """A tool rotated 90 deg about z, 1 cm off the goal along world x: R^T (p - p_d) points along the tool's -y."""
    g = G.make_pose(G.exp_so3([0, 0, np.pi / 2]), [0.01, 0.0, 0.0])
    g_d = G.make_pose(np.eye(3), [0.0, 0.0, 0.0])
    np.testing.assert_allclose(G.gcev(g, g_d)[:3], [0.0, -0.01, 0.0], atol=1e-15)
    g_d2 = G.make_pose(G.exp_so3([np.pi / 2, 0, 0]), [0.0, 0.0, 0.0])  # the goal's orientation does not enter
    g2 = g_d2 @ np.linalg.inv(g_d2) @ g
    np.testing.assert_allclose(G.gcev(g2, g_d2)[:3], [0.0, -0.01, 0.0], atol=1e-15)
