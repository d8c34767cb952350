"""Flexible beams (model/beam.py) against analytic and published results (model-reference.md §3)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import eigh
from scipy.optimize import brentq

from shell_manipulator_sim.model import beam as bm
from shell_manipulator_sim.model import beam_analytic as bma
from shell_manipulator_sim.model import beam_floating as bmf
from shell_manipulator_sim.model.rotating_beam import hong_cai_beam
from shell_manipulator_sim.params import load_params, replace_params

STEEL = dict(youngs_modulus=206e9, shear_modulus=206e9 / 2.6, density=7850.0)


def solid_rectangle(length: float, height: float, width: float) -> bm.BeamSectionProperties:
    return bm.BeamSectionProperties(length=length, area=height * width, inertia=width * height ** 3 / 12,
                                    shear_factor=5.0 / 6.0, **STEEL)


# ------------------------------------------------------------------------------------------ element

def test_element_stiffness_equals_przemieniecki_closed_form():
    for phi_target in (0.0, 0.05, 0.8):
        length, ei = 0.12, 4.0e5
        kga = 12 * ei / (phi_target * length ** 2) if phi_target else 1e30
        k, _ = bm.timoshenko_element_matrices(length, ei, kga, 11.8, 0.0, shear_deformable=phi_target > 0)
        closed = bm.przemieniecki_stiffness(length, ei, phi_target)
        assert np.allclose(k, closed, rtol=1e-12, atol=1e-9 * np.abs(closed).max())


def test_euler_bernoulli_element_mass_is_the_classical_consistent_mass():
    length, rho_a = 0.3, 5.0
    _, m = bm.timoshenko_element_matrices(length, 1.0, 1.0, rho_a, 0.0, shear_deformable=False)
    l = length
    classical = rho_a * l / 420 * np.array([[156, 22 * l, 54, -13 * l], [22 * l, 4 * l * l, 13 * l, -3 * l * l],
                                            [54, 13 * l, 156, -22 * l], [-13 * l, -3 * l * l, -22 * l, 4 * l * l]])
    assert np.allclose(m, classical, rtol=1e-12)


def test_shape_functions_interpolate_nodes_and_shear_strain_is_constant():
    n0 = bm.element_shape_functions(np.array([0.0, 1.0]), 0.2, 0.7)
    assert np.allclose(n0["v"], [[1, 0, 0, 0], [0, 0, 1, 0]], atol=1e-14)
    assert np.allclose(n0["psi"], [[0, 1, 0, 0], [0, 0, 0, 1]], atol=1e-14)
    n = bm.element_shape_functions(np.linspace(0, 1, 7), 0.2, 0.7)
    gamma = n["dv"] - n["psi"]
    assert np.allclose(gamma, gamma[0], atol=1e-12)                 # v' − ψ constant per element
    assert np.allclose(n["dpsi"], n["d2v"], atol=1e-10)               # hence ψ' = v'' (strain recovery)
    assert not np.allclose(gamma, 0.0)


def test_rod_element_gives_the_fixed_free_rod_frequencies():
    # torsion/axial helper for a 3-D frame: ω_k = (2k − 1) π c / (2L), c = √(stiffness / inertia)
    n, length, stiffness, inertia = 40, 0.85, 1.44e5, 0.0237
    k, m = np.zeros((n + 1, n + 1)), np.zeros((n + 1, n + 1))
    for e in range(n):
        ke, me = bm.rod_element_matrices(length / n, stiffness, inertia)
        k[e:e + 2, e:e + 2] += ke
        m[e:e + 2, e:e + 2] += me
    w = np.sqrt(eigh(k[1:, 1:], m[1:, 1:], eigvals_only=True)[:3])
    exact = (2 * np.arange(1, 4) - 1) * np.pi * np.sqrt(stiffness / inertia) / (2 * length)
    assert np.allclose(w, exact, rtol=2e-3)


# --------------------------------------------------------------- non-rotating natural frequencies

def test_analytic_roots_are_the_published_beta_l_values():
    # reference §3.2 (standard tables, e.g. Blevins)
    assert np.allclose(bma.euler_bernoulli_roots("clamped_free", 4), [1.87510, 4.69409, 7.85476, 10.99554], atol=2e-5)
    assert np.allclose(bma.euler_bernoulli_roots("clamped_clamped", 3), [4.73004, 7.85320, 10.99561], atol=2e-5)


@pytest.mark.parametrize("boundary", ["clamped_free", "clamped_clamped"])
def test_slender_timoshenko_fe_matches_euler_bernoulli_within_half_percent(boundary):
    beam = hong_cai_beam()                                           # L/r ≈ 750
    fe = bm.beam_modes(beam, boundary, 4, "timoshenko", n_elements=20).frequencies
    analytic = bma.euler_bernoulli_frequencies(beam, boundary, 4)
    assert np.all(np.abs(fe / analytic - 1.0) < 0.005)
    eb_fe = bm.beam_modes(beam, boundary, 4, "euler_bernoulli", n_elements=20).frequencies
    assert np.all(np.abs(eb_fe / analytic - 1.0) < 2e-4)            # EB element: converged to 0.02 %


def test_tip_mass_and_inertia_frequencies_match_the_frequency_equation():
    beam = solid_rectangle(1.0, 0.02, 0.02)
    m_t, j_t = 0.8 * beam.mass_per_length, 0.05 * beam.mass_per_length
    fe = bm.beam_modes(beam, "clamped_free", 3, "euler_bernoulli", 30,
                       bodies=[bm.AttachedBody(1.0, m_t, j_t)]).frequencies
    analytic = bma.euler_bernoulli_frequencies(beam, "clamped_free", 3, tip_mass=m_t, tip_inertia=j_t)
    assert np.allclose(fe, analytic, rtol=5e-4)
    # without tip inertia the determinant solves the closed-form equation of reference §3.2
    mu = 0.8
    roots = bma.euler_bernoulli_roots("clamped_free", 3, mass_ratio=mu)
    closed = 1 + np.cos(roots) * np.cosh(roots) + mu * roots * (np.cos(roots) * np.sinh(roots)
                                                                - np.sin(roots) * np.cosh(roots))
    assert np.all(np.abs(closed) < 1e-8 * np.cosh(roots))
    assert roots[0] < 1.87510                                        # a tip mass lowers the frequency


def test_sideways_offset_of_a_tip_body_acts_as_parallel_axis_inertia():
    # a centre of mass offset e_y along v adds m e_y² to the rotary inertia of the tip section
    beam = solid_rectangle(0.5, 0.03, 0.03)
    m, j, ey = 2.0, 0.001, 0.05
    offset = bm.beam_modes(beam, "clamped_free", 3, "euler_bernoulli", 20,
                           bodies=[bm.AttachedBody(0.5, m, j, (0.0, ey))]).frequencies
    analytic = bma.euler_bernoulli_frequencies(beam, "clamped_free", 3, tip_mass=m, tip_inertia=j + m * ey ** 2)
    assert np.allclose(offset, analytic, rtol=5e-4)


@pytest.mark.parametrize("boundary", ["clamped_free", "clamped_clamped"])
def test_stubby_timoshenko_beam_is_lower_than_euler_bernoulli_by_the_frequency_equation(boundary):
    beam = solid_rectangle(1.0, 0.2, 0.1)                             # L/h = 5
    exact = bma.timoshenko_frequencies(beam, boundary, 3)
    fe = bm.beam_modes(beam, boundary, 3, "timoshenko", 40).frequencies
    eb = bma.euler_bernoulli_frequencies(beam, boundary, 3)
    assert np.allclose(fe, exact, rtol=2e-3)                         # FE converges to the exact Timoshenko
    ratio = exact / eb
    assert np.all(ratio < 1.0) and np.all(np.diff(ratio) < 0.0)     # shear matters more for higher modes
    # the same frequency equation gives Euler–Bernoulli in the slender limit
    slender = hong_cai_beam()
    assert np.allclose(bma.timoshenko_frequencies(slender, boundary, 3),
                       bma.euler_bernoulli_frequencies(slender, boundary, 3), rtol=1e-3)


def test_rig_tube_timoshenko_correction_is_about_two_percent():
    params = load_params()
    arm = bm.BeamSectionProperties.from_structure(params.structure, params.structure.arm_length)
    assert arm.shear_flexibility == pytest.approx(0.0079, rel=0.02)   # reference §3.2: s² ≈ 0.0075
    exact = bma.timoshenko_frequencies(arm, "clamped_free", 1)[0]
    eb = bma.euler_bernoulli_frequencies(arm, "clamped_free", 1)[0]
    assert 0.01 < 1.0 - exact / eb < 0.03                            # reference: "about 1–2 %"


# ------------------------------------------------------------------------------- modes and fields

def test_mode_fields_match_analytic_euler_bernoulli_shapes():
    beam = hong_cai_beam()
    modes = bm.beam_modes(beam, "clamped_free", 3, "euler_bernoulli", 24, normalization="tip")
    x = np.linspace(0.0, beam.length, 41)
    roots = bma.euler_bernoulli_roots("clamped_free", 3)
    for k, bl in enumerate(roots):
        tip = bma.euler_bernoulli_mode("clamped_free", bl, beam.length, beam.length)
        for field, der, tol in (("v", 0, 1e-4), ("dv", 1, 1e-3), ("d2v", 2, 3e-2)):
            analytic = bma.euler_bernoulli_mode("clamped_free", bl, x, beam.length, der) / tip
            scale = np.abs(analytic).max()
            assert np.abs(modes.field(x, field)[:, k] - analytic).max() < tol * scale, (k, field)


def test_normalisations():
    beam = solid_rectangle(0.85, 0.1, 0.06)
    body = [bm.AttachedBody(0.85, 3.0, 0.01)]
    mass = bm.beam_modes(beam, "clamped_free", 3, bodies=body)
    assert np.allclose(mass.shapes.T @ mass.fe.mass @ mass.shapes, np.eye(3), atol=1e-10)
    assert np.all(mass.v(0.85) > 0)
    tip = bm.beam_modes(beam, "clamped_free", 3, bodies=body, normalization="tip")
    assert np.allclose(tip.v(0.85), 1.0)
    assert np.allclose(tip.frequencies, mass.frequencies)
    with pytest.raises(ValueError, match="free end"):
        bm.beam_modes(beam, "clamped_clamped", 2, normalization="tip")
    cc = bm.beam_modes(beam, "clamped_clamped", 2)
    assert np.allclose(cc.v(0.0), 0.0) and np.allclose(cc.v(0.85), 0.0)
    assert np.allclose(cc.psi(0.0), 0.0) and np.allclose(cc.psi(0.85), 0.0)


def test_modal_damping_matrix():
    modes = bm.beam_modes(solid_rectangle(1.0, 0.05, 0.05), "clamped_free", 3)
    c = modes.damping_matrix(0.015)
    assert np.allclose(c, np.diag(2 * 0.015 * modes.frequencies))


# ---------------------------------------------------------------------------------------- strain

@pytest.mark.parametrize("theory", ["timoshenko", "euler_bernoulli"])
def test_strain_is_gauge_distance_times_curvature_under_a_tip_load(theory):
    beam = solid_rectangle(0.85, 0.1, 0.06)
    length, load, d = beam.length, 2000.0, 0.05
    x_g = 0.5 * length
    fe = bm.beam_fe(beam, "clamped_free", theory, 20)
    force = np.zeros(fe.n_dof)
    force[-2] = load                                                 # +y at the tip
    # exact static solution: curvature M/EI = P(L − x)/EI; the −y fibre is in tension
    exact_strain = d * load * (length - x_g) / beam.bending_stiffness
    shear = load * length / beam.shear_stiffness if theory == "timoshenko" else 0.0
    exact_tip = load * length ** 3 / (3 * beam.bending_stiffness) + shear
    errors, rms = [], []
    for n in (2, 3, 4):
        modes = bm.beam_modes(beam, "clamped_free", n, theory, 20)
        q = modes.static_response(force)
        strain = modes.strain_row(x_g, fibre_y=-d) @ q
        errors.append(abs(strain / exact_strain - 1.0))
        # strain all along the beam: the modal (Ritz) solution is optimal in the energy norm, so its
        # mean-square curvature error can only shrink as modes are added
        x_all = (np.arange(400) + 0.5) * length / 400
        strain_all = modes.strain_row(x_all, fibre_y=-d) @ q
        rms.append(np.sqrt(np.mean((strain_all - d * load * (length - x_all) / beam.bending_stiffness) ** 2)))
        assert modes.strain_row(x_g, fibre_y=+d) @ q == pytest.approx(-strain)     # opposite face
        assert modes.v(length) @ q == pytest.approx(exact_tip, rel=1e-2)
        # the strain row is −y_f times the curvature of the mode shapes: finite differences of v and of ψ
        x, h = 0.37 * length, 1e-4                                   # inside an element
        curvature = (modes.v(x + h) - 2 * modes.v(x) + modes.v(x - h)) / h ** 2
        rotation_rate = (modes.psi(x + h) - modes.psi(x - h)) / (2 * h)
        assert np.allclose(modes.strain_row(x, -d), d * curvature, rtol=1e-4)
        assert np.allclose(modes.strain_row(x, -d), d * rotation_rate, rtol=1e-6)
        # on a node (x_g for an even mesh) the recovery is the mean of both elements
        side = 0.5 * (modes.strain_row(x_g - 1e-9, -d) + modes.strain_row(x_g + 1e-9, -d))
        assert np.allclose(modes.strain_row(x_g, -d), side, rtol=1e-6)
    assert rms[0] > rms[1] > rms[2]                                  # converges with modes kept
    assert errors[2] < 0.015                                         # at the gauge, 4 modes: within 1.5 %
    full = bm.beam_modes(beam, "clamped_free", len(fe.free), theory, 20)
    assert full.strain_row(x_g, -d) @ full.static_response(force) == pytest.approx(exact_strain, rel=1e-9)


# ------------------------------------------------------------------------- floating-frame matrices

def test_arc_length_matrices_give_the_southwell_ratios_of_reference_3_6():
    modes = bm.beam_modes(hong_cai_beam(), "clamped_free", 3, "euler_bernoulli", 20)
    f = bmf.floating_frame_matrices(modes)
    assert np.allclose(np.diag(f.stiffening_centrifugal) / np.diag(f.modal_mass), [1.19, 6.48, 17.9], rtol=3e-3)
    assert f.frequencies[0] == pytest.approx(2.911, abs=1e-3)       # reference §3.6
    # the mass-weighted arc length equals ∫N_c Φ'ᵀΦ' dx (two independent routes, with hub radius and tip mass)
    tip = bm.AttachedBody(8.0, 0.3)
    modes = bm.beam_modes(hong_cai_beam(), "clamped_free", 3, "euler_bernoulli", 20, bodies=[tip])
    f = bmf.floating_frame_matrices(modes, root_radius=0.7)
    fe = modes.fe
    for load, matrix in (("centrifugal", f.stiffening_centrifugal), ("axial", f.stiffening_axial)):
        k_geo = modes.shapes.T @ fe.geometric_stiffness(fe.axial_force_per_unit_load(0.7, load)) @ modes.shapes
        assert np.allclose(matrix, k_geo, rtol=1e-10, atol=1e-12 * np.abs(k_geo).max())
    # a plain beam: no sideways offsets, so no gyroscopic matrix or constant centrifugal load
    assert np.allclose(f.gyroscopic, 0.0) and np.allclose(f.centrifugal_load, 0.0)
    zero = bmf.floating_frame_matrices(modes, root_radius=0.7, stiffening=False)
    assert np.allclose(zero.stiffening_centrifugal, 0.0) and np.allclose(zero.stiffening_axial, 0.0)
    assert np.allclose(zero.modal_mass, f.modal_mass) and np.allclose(zero.rotation_coupling, f.rotation_coupling)


def test_rigid_invariants_of_a_beam_with_a_tip_mass():
    beam = solid_rectangle(1.2, 0.05, 0.04)
    a, m_t = 0.3, 2.5
    modes = bm.beam_modes(beam, "clamped_free", 2, "timoshenko", 12, bodies=[bm.AttachedBody(1.2, m_t, 0.02)])
    f = bmf.floating_frame_matrices(modes, root_radius=a)
    rho_a, length = beam.mass_per_length, beam.length
    assert f.mass == pytest.approx(rho_a * length + m_t, rel=1e-12)
    assert f.first_moment[0] == pytest.approx(rho_a * (a * length + length ** 2 / 2) + m_t * (a + length), rel=1e-12)
    j0 = rho_a * ((a + length) ** 3 - a ** 3) / 3 + m_t * (a + length) ** 2 + beam.rotary_inertia_per_length * length + 0.02
    assert f.rotational_inertia == pytest.approx(j0, rel=1e-12)
    # S = ∫ρA (a+x) Φ dx + ∫ρI Φ_ψ dx + m_t (a+L) Φ(L) + J_t Φ_ψ(L), by an independent fine quadrature
    x = np.linspace(0, length, 4001)
    w = np.full(x.size, length / (x.size - 1))
    w[[0, -1]] *= 0.5
    s = (rho_a * (w * (a + x)) @ modes.v(x) + beam.rotary_inertia_per_length * w @ modes.psi(x)
         + m_t * (a + length) * modes.v(length) + 0.02 * modes.psi(length))
    assert np.allclose(f.rotation_coupling, s, rtol=1e-6)


def _exact_kinetic_energy(modes, root_radius, body, theta_dot, q, q_dot, velocity):
    """Brute force: Σ ½m|V + θ̇ k×p + ṗ|² + ½j(θ̇ + ψ̇)² over a fine midpoint grid and the body (exact rotation)."""
    beam = modes.fe.properties
    n_pts = 600
    x = (np.arange(n_pts) + 0.5) * beam.length / n_pts
    dx = beam.length / n_pts
    v_rows, psi_rows = modes.v(x), modes.psi(x)
    h = np.array([modes.arc_length_matrix(xi) for xi in x])

    def beam_positions(qq):
        return np.column_stack([root_radius + x - 0.5 * np.einsum("i,pij,j->p", qq, h, qq), v_rows @ qq])

    def body_position(qq):
        hb = modes.arc_length_matrix(body.position)
        psi = modes.psi(body.position) @ qq
        ex, ey = body.offset
        return np.array([root_radius + body.position - 0.5 * qq @ hb @ qq + ex * np.cos(psi) - ey * np.sin(psi),
                         modes.v(body.position) @ qq + ex * np.sin(psi) + ey * np.cos(psi)])

    eps = 1e-6
    total = 0.0
    for pos, mass in ((beam_positions, beam.mass_per_length * dx), (body_position, body.mass)):
        p = pos(q)
        p_dot = (pos(q + eps * q_dot) - pos(q - eps * q_dot)) / (2 * eps)
        p, p_dot = np.atleast_2d(p), np.atleast_2d(p_dot)
        vel = np.asarray(velocity) + theta_dot * np.column_stack([-p[:, 1], p[:, 0]]) + p_dot
        total += 0.5 * np.sum(mass * (vel ** 2).sum(axis=1))
    total += 0.5 * beam.rotary_inertia_per_length * dx * np.sum((theta_dot + psi_rows @ q_dot) ** 2)
    total += 0.5 * body.inertia * (theta_dot + modes.psi(body.position) @ q_dot) ** 2
    return total


def test_kinetic_energy_quadratic_form_matches_exact_kinematics_to_third_order():
    # a tip body offset both ways exercises every invariant: S, W, f_c, M_soft, D, G_x, G_y, L̄
    beam = solid_rectangle(1.0, 0.03, 0.03)
    body = bm.AttachedBody(1.0, 4.0, 0.03, (0.08, -0.12))
    modes = bm.beam_modes(beam, "clamped_free", 3, "timoshenko", 10, bodies=[body])
    a = 0.4
    f = bmf.floating_frame_matrices(modes, root_radius=a)
    rng = np.random.default_rng(3)
    q0 = rng.normal(size=3) * 0.02 / np.abs(modes.v(1.0)).max()
    qd0 = rng.normal(size=3) * 0.2 / np.abs(modes.v(1.0)).max()
    theta_dot, velocity = 1.7, (0.3, -0.5)
    errors = []
    for scale in (0.25, 0.125):                                      # tip deflection ≈ 5 mm, then 2.5 mm
        q, qd = scale * q0, scale * qd0
        exact = _exact_kinetic_energy(modes, a, body, theta_dot, q, qd, velocity)
        model = f.kinetic_energy(theta_dot, q, qd, velocity)
        rigid = f.kinetic_energy(theta_dot, 0 * q, 0 * qd, velocity)
        second_order = abs(model - rigid)
        errors.append(abs(exact - model))
        assert errors[-1] < 1e-3 * second_order
    # the remainder is of third order: halving the deformation divides it by about 8
    assert errors[0] / errors[1] > 6.0


def test_point_kinematics_of_an_offset_point():
    modes = bm.beam_modes(solid_rectangle(0.85, 0.1, 0.06), "clamped_free", 2)
    pk = bmf.point_kinematics(modes, 0.29, offset=(0.0, 0.09), root_radius=0.05)
    assert np.allclose(pk.P, [0.34, 0.09])
    q = np.array([1e-3, -4e-4])
    psi = modes.psi(0.29) @ q
    expected = np.array([0.34 - 0.5 * q @ modes.arc_length_matrix(0.29) @ q - 0.09 * np.sin(psi),
                         modes.v(0.29) @ q + 0.09 * np.cos(psi)])
    assert np.allclose(pk.position(q), expected, atol=1e-11)
    jac = np.column_stack([(pk.position(q + 1e-7 * e) - pk.position(q - 1e-7 * e)) / 2e-7 for e in np.eye(2)])
    assert np.allclose(pk.jacobian(q), jac, rtol=1e-6, atol=1e-12)


# ----------------------------------------------------------------- stiffening: rotation and gravity

# Flapwise ω/√(EI/(ρA L⁴)) of a uniform rotating cantilever, zero hub radius, against the rotation
# parameter λ = Ω/√(EI/(ρA L⁴)) (Wright, Smith, Thresher & Wang 1982, J. Appl. Mech. 49; Hodges & Rutkowski 1981);
# in-plane (chordwise) frequencies satisfy ω_in² = ω_flap² − Ω².
ROTATING_CANTILEVER = {1: 3.6817, 2: 4.1373, 3: 4.7973, 4: 5.5850, 5: 6.4495, 6: 7.3604, 10: 11.2023, 12: 13.1702}


def test_first_frequency_of_a_rotating_cantilever_rises_with_speed_as_published():
    beam = hong_cai_beam()
    unit = np.sqrt(beam.bending_stiffness / (beam.mass_per_length * beam.length ** 4))
    errors = {}
    for n in (2, 3, 4):
        f = bmf.floating_frame_matrices(bm.beam_modes(beam, "clamped_free", n, "euler_bernoulli", 20))
        rates = np.array(list(ROTATING_CANTILEVER)) * unit
        in_plane = np.array([f.rotating_frequencies(r)[0] for r in rates])
        assert np.all(np.diff(in_plane) > 0.0)                      # stiffening beats softening
        flap = np.sqrt(in_plane ** 2 + rates ** 2) / unit
        errors[n] = np.abs(flap / np.array(list(ROTATING_CANTILEVER.values())) - 1.0)
        assert errors[n].max() < 0.01
    assert errors[2].max() > errors[3].max() > errors[4].max()     # converges with modes kept
    assert errors[4].max() < 1.5e-3
    # Southwell: ω² = ω0² + K1 Ω² for small Ω with K1 = 1.193 (flapwise), 0.193 in-plane
    f = bmf.floating_frame_matrices(bm.beam_modes(beam, "clamped_free", 4, "euler_bernoulli", 20))
    small = 0.05 * unit
    k1 = (f.rotating_frequencies(small)[0] ** 2 - f.frequencies[0] ** 2) / small ** 2
    assert k1 + 1.0 == pytest.approx(1.193, abs=2e-3)


def test_full_fe_with_centrifugal_geometric_stiffness_reproduces_the_table():
    beam = hong_cai_beam()
    unit = np.sqrt(beam.bending_stiffness / (beam.mass_per_length * beam.length ** 4))
    fe = bm.beam_fe(beam, "clamped_free", "euler_bernoulli", 20)
    k_c = fe.geometric_stiffness(fe.axial_force_per_unit_load(0.0, "centrifugal"))
    free = np.ix_(fe.free, fe.free)
    for lam, published in ROTATING_CANTILEVER.items():
        rate2 = (lam * unit) ** 2
        flap = eigh((fe.stiffness + rate2 * k_c)[free], fe.mass[free], eigvals_only=True)[0]
        assert np.sqrt(flap) / unit == pytest.approx(published, rel=1e-4)
        in_plane = eigh((fe.stiffness + rate2 * (k_c - fe.translational_mass))[free], fe.mass[free],
                        eigvals_only=True)[0]
        assert np.sqrt(in_plane + rate2) / unit == pytest.approx(published, rel=1e-4)


def test_self_weight_buckling_of_a_standing_column_is_greenhills():
    # a standing cantilever buckles under its own weight at ρAgL³/EI = 7.837 (Greenhill 1881)
    beam = hong_cai_beam()
    f = bmf.floating_frame_matrices(bm.beam_modes(beam, "clamped_free", 4, "euler_bernoulli", 20))
    unit = beam.bending_stiffness / (beam.mass_per_length * beam.length ** 3)

    def lowest(load):   # body force along the beam axis toward the root (gravity on a standing column)
        return np.linalg.eigvalsh(f.tangent_stiffness(0.0, (-load * unit, 0.0)))[0]

    assert brentq(lowest, 1.0, 20.0) == pytest.approx(7.837, rel=1e-3)
    assert lowest(-5.0) > f.modal_stiffness[0, 0] > lowest(5.0)     # tension stiffens, compression softens


@pytest.mark.parametrize("theory", ["euler_bernoulli", "timoshenko"])
def test_tip_load_buckling_is_euler_or_engesser(theory):
    beam = solid_rectangle(1.0, 0.2, 0.1)
    heavy = 1.0e6
    modes = bm.beam_modes(beam, "clamped_free", 4, theory, 20, bodies=[bm.AttachedBody(1.0, heavy)])
    f = bmf.floating_frame_matrices(modes)
    euler = np.pi ** 2 * beam.bending_stiffness / (4 * beam.length ** 2)
    expected = euler if theory == "euler_bernoulli" else euler / (1 + euler / beam.shear_stiffness)

    def lowest(acc):
        return np.linalg.eigvalsh(f.tangent_stiffness(0.0, (-acc, 0.0)))[0]

    # the beam's own weight (157 kg against 1e6 kg on the tip) shifts the critical load by < 1e-4
    critical = brentq(lowest, 1e-3 * euler / heavy, 2 * euler / heavy) * heavy
    assert critical == pytest.approx(expected, rel=2e-3)


# ---------------------------------------------------------------------------------------- rig beams

def test_rig_beams_from_the_parameter_file():
    params = load_params()
    rig = bmf.rig_beams(params)
    s = params.structure
    assert rig.arm.n_modes == s.modes_per_beam and rig.cross_horizontal.n_modes == s.out_of_plane_modes
    arm = bm.BeamSectionProperties.from_structure(s, s.arm_length)
    assert np.allclose(rig.arm.frequencies, bma.timoshenko_frequencies(arm, "clamped_free", s.modes_per_beam),
                       rtol=2e-3)
    cross = bm.BeamSectionProperties.from_structure(s, s.cross_beam_length)
    assert np.allclose(rig.cross_vertical.frequencies,
                       bma.timoshenko_frequencies(cross, "clamped_clamped", s.modes_per_beam), rtol=3e-3)
    # beam 4 carries ramming mass + shell: total mass, combined centre and inertia (parallel axes)
    body = rig.tail_body
    assert body.mass == pytest.approx(s.ramming_mass.mass + s.shell.mass)
    x_c = (s.ramming_mass.mass * s.ramming_mass.position[0] + s.shell.mass * s.shell.position[0]) / body.mass
    assert s.cross_beam_x - s.tail_beam_length - body.offset[0] == pytest.approx(x_c)
    assert body.inertia > s.ramming_mass.inertia + s.shell.inertia
    # lighter without the shell: higher first frequency of beam 4
    unloaded = bmf.rig_beams(replace_params(params, {"effects.shell_load": False}))
    assert unloaded.tail.frequencies[0] > rig.tail.frequencies[0]
    # beam 4 points toward the axis: compressed by the centrifugal load (D < 0), beams 1, 2 stretched
    assert np.all(np.diag(rig.tail_frame.stiffening_centrifugal) < 0)
    assert np.all(np.diag(rig.arm_frame.stiffening_centrifugal) > 0)
    h = params.hydraulics
    assert rig.rod_attachment == pytest.approx((h.rod_attachment[0] - s.arm_root_x, h.rod_attachment[1]))
    zero = bmf.rig_beams(replace_params(params, {"effects.dynamic_stiffening": False}))
    assert np.allclose(zero.arm_frame.stiffening_centrifugal, 0.0)
    arrays = rig.arm_frame.arrays()
    assert all(a.dtype == np.float64 for a in arrays.values())
