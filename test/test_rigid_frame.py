"""Rigid welded frame (model/frame.py) and the assembled model: inertia, kinematics, statics, energy."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from shell_manipulator_sim.model import frame as fr
from shell_manipulator_sim.model.simulation import Simulator, simulate
from shell_manipulator_sim.model.build import energy_terms
from shell_manipulator_sim.params import load_params, replace_params


@pytest.fixture(scope="module")
def params():
    return replace_params(load_params(), {"effects.flexible_frame": False})


def state(q, qd):
    return np.concatenate([q, qd])


def prepared(bv, q):
    cache = np.zeros(fr.CACHE_LENGTH)
    fr.body_prepare(np.asarray(q, float), bv, cache)
    return cache


def point(bv, q, qd, k):
    n = len(q)
    y = state(q, qd)
    W = np.zeros((3, fr.N_RIGID))
    out = fr.body_point(y, n, bv, prepared(bv, q), k, W, 0)
    return np.array(out[0:3]), np.array(out[3:6]), W.copy(), np.array(out[6:9])


def mass_matrix(bv, q):
    W = np.zeros((6, 6))
    fr.body_mass_matrix(np.asarray(q, float), bv, prepared(bv, q), W)
    return W


def test_inertia_properties_match_the_parameter_set():
    # model-reference §7.1 [C]: 182.9 / 227.9 kg, x_G 0.519 / 0.545 m, J_axis 65.8 / 86.4 kg m^2, the figures of
    # the reference's reconstruction (config/rig_reconstruction.yaml; the defaults carry the seed-calibrated
    # masses and geometry, issue 26)
    reconstruction = load_params(Path(__file__).resolve().parent.parent / "config" / "rig_reconstruction.yaml")
    for shell, mass, x_g, j in ((False, 182.9, 0.519, 65.8), (True, 227.9, 0.545, 86.4)):
        props = fr.frame_properties(replace_params(reconstruction, {"effects.shell_load": shell}))
        assert props.mass == pytest.approx(mass, abs=0.1)
        assert props.centre_of_mass[0] == pytest.approx(x_g, abs=1e-3)
        assert props.axis_inertia == pytest.approx(j, abs=0.1)


def test_kinetic_energy_equals_the_sum_over_the_parts(params):
    props = fr.frame_properties(params)
    bv = fr.frame_vector(params)
    rng = np.random.default_rng(7)
    q = np.array([1e-5, -2e-5, 3e-5, -2.6, 1e-4, -2e-4])
    qd = rng.normal(size=6) * np.array([0.01, 0.01, 0.01, 1.0, 0.01, 0.01])
    M = mass_matrix(bv, q)
    assert np.allclose(M, M.T) and np.all(np.linalg.eigvalsh(M) > 0)
    c, s = math.cos(q[3]), math.sin(q[3])
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    omega = np.array([qd[4], qd[5], qd[3]])
    total = 0.0
    for part in props.parts:
        bv_p = bv.copy()
        bv_p[fr.POINTS + 3 * fr.POINT_LUMPED_MASS:fr.POINTS + 3 * fr.POINT_LUMPED_MASS + 3] = part.position
        _, v, _, _ = point(bv_p, q, qd, fr.POINT_LUMPED_MASS)
        own = R @ np.diag(part.inertia) @ R.T
        total += 0.5 * part.mass * v @ v + 0.5 * omega @ own @ omega
    assert 0.5 * qd @ M @ qd == pytest.approx(total, rel=1e-9)


@pytest.mark.parametrize("k", range(fr.N_POINTS))
def test_point_jacobian_and_bias_are_derivatives_of_the_position(params, k):
    bv = fr.frame_vector(params)
    q = np.array([2e-5, -1e-5, 5e-6, -3.0, 2e-4, -1e-4])
    qd = np.array([0.01, -0.02, 0.005, -1.4, 0.03, 0.02])
    r, v, J, bias = point(bv, q, qd, k)
    eps = 1e-7
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = eps
        fd = (point(bv, q + dq, qd, k)[0] - point(bv, q - dq, qd, k)[0]) / (2 * eps)
        # Z rows drop the products of the small tilts with theta (documented in frame.py)
        rows = slice(0, 3) if j != fr.I_THETA else slice(0, 2)
        assert np.allclose(J[rows, j], fd[rows], atol=1e-8), (k, j)
    assert np.allclose(v, J @ qd)
    dt = 1e-6
    jdot = (point(bv, q + qd * dt, qd, k)[2] - point(bv, q - qd * dt, qd, k)[2]) / (2 * dt)
    assert np.allclose(bias, jdot @ qd, atol=1e-7)


def test_gravity_force_is_minus_the_potential_gradient(params):
    bv = fr.frame_vector(params)
    q = np.array([1e-5, 2e-5, 0.0, -2.9, 1e-4, 2e-4])
    W = np.zeros((6, 6))
    F = np.zeros((1, 6))
    fr.body_forces(state(q, np.zeros(6)), 6, bv, prepared(bv, q), 9.81, F, 0)

    def potential(qq):
        return fr.body_energy(state(qq, np.zeros(6)), 6, bv, prepared(bv, qq), 9.81, W)[1]
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = 1e-6
        assert F[0, j] == pytest.approx(-(potential(q + dq) - potential(q - dq)) / 2e-6, rel=1e-6, abs=1e-6)


def hand_force_balance(params):
    """Journal reactions on the bearings (left, right) of the frame at rest at theta_0, by hand.

    Frame weight W at the centre of mass, cylinder force F_C e at B (z = +b) from the moment balance about
    the hub axis, the two reactions at z = +-b from the X-Y force balance and the moments about X and Y.
    """
    s, h = params.structure, params.hydraulics
    g = params.environment.gravity
    parts = [(2 * s.hub_mass, 0.0, 0.0, 0.0), (s.ramming_mass.mass, *s.ramming_mass.position, 0.0)]
    line = s.material.density * s.section.area
    parts += [(line * s.arm_length, s.arm_root_x + s.arm_length / 2, 0.0, 0.0),     # beams 1 + 2 (z = +-b)
              (line * s.arm_length, s.arm_root_x + s.arm_length / 2, 0.0, 0.0),
              (line * s.cross_beam_length, s.cross_beam_x, 0.0, 0.0),
              (line * s.tail_beam_length, s.cross_beam_x - s.tail_beam_length / 2, 0.0, 0.0)]
    if params.effects.shell_load:
        parts.append((s.shell.mass, *s.shell.position, 0.0))
    m = sum(p[0] for p in parts)
    xg = sum(p[0] * p[1] for p in parts) / m
    yg = sum(p[0] * p[2] for p in parts) / m
    th = params.motion.initial_angle
    c, sn = math.cos(th), math.sin(th)
    G = np.array([c * xg - sn * yg, sn * xg + c * yg])
    b = s.hub_half_span
    B = np.array([c * h.rod_attachment[0] - sn * h.rod_attachment[1], sn * h.rod_attachment[0] + c * h.rod_attachment[1], b])
    A = np.array([h.support_position[0], h.support_position[1], b + h.support_axial_offset])
    e = (B - A) / np.linalg.norm(B - A)
    W = m * g
    F_c = -(G[0] * -W) / (B[0] * e[1] - B[1] * e[0])          # moment about Z: F_C (B x e)_z + (G x W)_z = 0
    F = F_c * e
    # unknowns: R_Lx, R_Ly, R_Rx, R_Ry
    A_mat = np.array([[1, 0, 1, 0], [0, 1, 0, 1], [0, -b, 0, b], [b, 0, -b, 0]], float)
    rhs = -np.array([F[0], F[1] - W,
                     B[1] * F[2] - b * F[1],                    # M_x = y F_z - z F_y (W at z = 0)
                     b * F[0] - B[0] * F[2]])                   # M_y = z F_x - x F_z
    R = np.linalg.solve(A_mat, rhs)
    return R[:2], R[2:], F_c


@pytest.mark.parametrize("shell", [True, False])
def test_static_journal_loads_match_a_hand_force_balance(params, shell):
    p = replace_params(params, {"effects.shell_load": shell, "effects.cylinder_inertia": False,
                                "motion.settle_time": 100.0})   # hold at theta_0
    r = simulate(p, duration=1.0, output_rate=2000.0)
    keep = r.t > 0.3                                              # average the ringing of the luffing mode out
    left = np.array([r.signals["contact_left_x"][keep].mean(), r.signals["contact_left_y"][keep].mean()])
    right = np.array([r.signals["contact_right_x"][keep].mean(), r.signals["contact_right_y"][keep].mean()])
    exp_left, exp_right, f_c = hand_force_balance(p)
    assert np.linalg.norm(left - exp_left) < 0.005 * np.linalg.norm(exp_left)
    assert np.linalg.norm(right - exp_right) < 0.005 * np.linalg.norm(exp_right)
    assert r.signals["cylinder_force"][keep].mean() == pytest.approx(f_c, rel=0.01)
    # the cylinder side carries more: left ~ |F_C + W/2|, right ~ W/2 (model-reference §7.5)
    assert np.linalg.norm(exp_left) > 1.5 * np.linalg.norm(exp_right)
    if shell:
        # the defaults' magnitudes (hand balance 2559 / 1335 N with the seed-calibrated 160 kg ramming mass;
        # 2386 / 1115 N with config/rig_reconstruction.yaml's 120 kg)
        assert 2450 < np.linalg.norm(exp_left) < 2700 and 1250 < np.linalg.norm(exp_right) < 1420


CONSERVATIVE = {"joints.restitution": 1.0, "effects.joint_friction": False, "effects.cylinder_friction": False,
                "hydraulics.support_damping_ratio": 0.0, "hydraulics.leakage_coefficient": 0.0,
                "motion.controller.position_gain": 0.0, "motion.controller.velocity_feedforward": 0.0,
                "effects.varying_oil_mass": False}


def energy_history(p, duration):
    sim = Simulator(p, output_rate=2000.0)
    r = sim.advance(duration)
    terms = np.array([energy_terms(sim.model, t, y) for t, y in zip(r.t, r.states)])
    return r, terms


def test_energy_is_conserved_without_damping_and_friction(params):
    # valve closed, elastic contacts: kinetic + gravity + contact + support spring + oil energy is constant.
    # Bound: 1e-4 J over 0.3 s at tight tolerances; the terms exchange ~0.2 J (m g c alone is 0.056 J).
    p = replace_params(params, {**CONSERVATIVE, "solver.rtol": 1e-8, "solver.atol_position": 1e-11,
                                "solver.atol_velocity": 1e-9, "solver.atol_pressure": 0.1, "solver.max_step": 2e-5})
    r, terms = energy_history(p, 0.3)
    total = terms.sum(axis=1)
    exchanged = (terms.max(axis=0) - terms.min(axis=0))
    assert exchanged[0] > 0.05 and exchanged[2] > 0.03          # it moves: kinetic and contact energy change
    assert np.abs(total - total[0]).max() < 1e-4
    assert r.stats["impacts"]["left"] + r.stats["impacts"]["right"] >= 2


def test_energy_never_increases_with_damping_and_friction(params):
    p = replace_params(params, {"hydraulics.leakage_coefficient": 0.0, "motion.controller.position_gain": 0.0,
                                "motion.controller.velocity_feedforward": 0.0, "effects.varying_oil_mass": False})
    r, terms = energy_history(p, 0.4)
    f = p.friction
    z, fv = r.state("friction_z"), r.state("friction_F_v")
    stored = 0.5 * f.k0 * z ** 2 + f.T_c * fv ** 2 / (2 * f.k2)   # bristles and the Maxwell element of F_v
    total = terms.sum(axis=1) + stored
    assert np.diff(total).max() <= 1e-7
    assert total[-1] < total[0] - 0.02
