"""Clearance joints (model/contact.py): contact laws, hysteresis damping, joint friction, axial contact."""
from __future__ import annotations

import math

import pytest
from scipy.integrate import quad, solve_ivp

from shell_manipulator_sim.model import contact as ct
from shell_manipulator_sim.params import load_params, replace_params


@pytest.fixture(scope="module")
def params():
    return load_params()


def joint(params, **overrides):
    return ct.joint_vector(replace_params(params, {f"joints.{k}": v for k, v in overrides.items()}))


def single_impact_restitution(jp, v_in=0.1, mass=15.0):
    """A mass (one hub) hits the bearing wall at v_in; returns |rebound velocity| / v_in.

    The impact velocity is latched at v_in, as the solver does at contact onset.
    """
    c = jp[ct.CLEARANCE]

    def rhs(t, s):
        y_b, v_b = s          # bearing centre moves in -Y; the journal sits at e = (0, -y_b)
        fx, fy, torque, delta, vn, fn = ct.radial_joint(0.0, -y_b, 0.0, v_b, 0.0, v_in, True, jp)
        return [v_b, fy / mass]

    def leaves(t, s):
        return -s[0] - c - 1e-15
    leaves.terminal, leaves.direction = True, -1
    sol = solve_ivp(rhs, [0.0, 0.05], [-c - 1e-15, -v_in], rtol=1e-10, atol=1e-16, events=leaves, max_step=1e-6)
    assert sol.t_events[0].size == 1, "the mass did not leave the contact"
    return sol.y[1, -1] / v_in


# Range of validity of each law (restitution c_e) and the deviation allowed there. LN is derived for
# c_e -> 1; Flores 2011, Hu-Guo 2015 and Gonthier 2004 are meant for the whole range.
VALIDITY = {
    "lankarani_nikravesh": ((0.9, 0.95), 0.015),
    "flores": ((0.3, 0.5, 0.7, 0.9, 0.95), 0.05),
    "hu_guo": ((0.3, 0.5, 0.7, 0.9, 0.95), 0.03),
    "gonthier": ((0.3, 0.5, 0.7, 0.8, 0.9, 0.95), 0.035),
}


@pytest.mark.parametrize("law", ct.DAMPING_LAWS)
def test_damping_law_delivers_its_restitution(params, law):
    values, tolerance = VALIDITY[law]
    for ce in values:
        jp = joint(params, damping_law=law, restitution=ce, contact_law="lankarani_nikravesh")
        e = single_impact_restitution(jp)
        assert abs(e - ce) <= tolerance, f"{law}: c_e = {ce} gives {e:.4f}"


def test_lankarani_nikravesh_fails_outside_its_range(params):
    # the test above can fail: LN's hysteresis factor is far off for a plastic impact
    jp = joint(params, damping_law="lankarani_nikravesh", restitution=0.5, contact_law="lankarani_nikravesh")
    assert single_impact_restitution(jp) > 0.65


def test_elastic_restitution_and_law_independence(params):
    # c_e = 1: no hysteresis; and with F = F_e(delta)(1 + chi v/v0) the rebound depends only on chi
    # (m v dv = -(1 + chi v / v0) dU), not on the elastic law
    for law in ct.CONTACT_LAWS:
        assert single_impact_restitution(joint(params, contact_law=law, restitution=1.0)) == pytest.approx(1.0, abs=1e-5)
    e = [single_impact_restitution(joint(params, contact_law=law, restitution=0.8)) for law in ct.CONTACT_LAWS]
    assert max(e) - min(e) < 1e-4


def test_conformal_law_limits_and_seed_magnitude(params):
    jp = ct.joint_vector(params)
    c, L, E = jp[ct.CLEARANCE], jp[ct.LENGTH], jp[ct.E_STAR]
    # delta << c: F -> (pi/2) E* L delta^1.5 / sqrt(2 c)
    d = 1e-4 * c
    assert ct.radial_elastic_force(d, jp) == pytest.approx(0.5 * math.pi * E * L * d ** 1.5 / math.sqrt(2 * c), rel=1e-4)
    # delta >> c: F -> (pi/2) E* L delta / sqrt(2)
    d = 1e4 * c
    assert ct.radial_elastic_force(d, jp) == pytest.approx(0.5 * math.pi * E * L * d / math.sqrt(2), rel=1e-4)
    # model-reference §2.4: 3253 N needs about 2.3 um at c = 0.025 mm, L = 40 mm (the reconstruction's L; the
    # calibrated default is 28.3 mm, the force scales with L)
    jp40 = joint(params, contact_length=0.040)
    assert 3000 < ct.radial_elastic_force(2.3e-6, jp40) < 3500
    assert ct.radial_elastic_force(2.3e-6, jp) == pytest.approx(
        ct.radial_elastic_force(2.3e-6, jp40) * params.joints.contact_length / 0.040, rel=1e-9)
    assert ct.radial_elastic_force(0.0, jp) == 0.0 and ct.radial_elastic_force(-1e-6, jp) == 0.0


def test_lankarani_nikravesh_stiffness_and_pereira_exponent(params):
    jp = joint(params, contact_law="lankarani_nikravesh")
    j = params.joints
    k = 4 / 3 * j.effective_modulus * math.sqrt(j.bearing_radius * j.journal_radius / j.radial_clearance)
    assert ct.radial_elastic_force(1e-6, jp) == pytest.approx(k * 1e-9, rel=1e-12)
    # the two branches of Pereira's Y meet at 0.34954 mm; reference values n(0.025) = 1.289, n(0.5) = 1.163
    assert ct.pereira_exponent(0.34954 - 1e-9) == pytest.approx(ct.pereira_exponent(0.34954 + 1e-9), abs=1e-4)
    assert ct.pereira_exponent(0.025) == pytest.approx(1.289, abs=2e-3)
    assert ct.pereira_exponent(0.5) == pytest.approx(1.163, abs=2e-3)


@pytest.mark.parametrize("law", ct.CONTACT_LAWS)
def test_elastic_energy_is_the_work_of_the_force(params, law):
    jp = joint(params, contact_law=law)
    for d in (3e-7, 2e-6, 1e-5):
        work, _ = quad(lambda x: ct.radial_elastic_force(x, jp), 0.0, d, epsabs=0, epsrel=1e-11)
        assert ct.radial_elastic_energy(d, jp) == pytest.approx(work, rel=1e-8)


def test_modified_coulomb_friction(params):
    jp = ct.joint_vector(params)
    j = params.joints
    ex, ey = 0.0, -(j.radial_clearance + 2e-6)     # journal below the bearing centre: bearing rests on it
    slow = j.friction_v0 / j.bearing_radius * 0.5  # slip below v0: no friction
    fx, fy, torque, delta, vn, fn = ct.radial_joint(ex, ey, 0.0, 0.0, slow, 1e-3, True, jp)
    assert torque == 0.0 and fx == 0.0 and fn > 0.0
    for omega in (0.5, -0.5):                      # sliding: full mu, opposing the hub rotation
        fx, fy, torque, delta, vn, fn = ct.radial_joint(ex, ey, 0.0, 0.0, omega, 1e-3, True, jp)
        assert torque == pytest.approx(-math.copysign(j.friction_coefficient * fn * j.bearing_radius, omega))
        assert math.hypot(fx, fy) == pytest.approx(fn * math.hypot(1, j.friction_coefficient))
    mid = 0.5 * (j.friction_v0 + j.friction_v1) / j.bearing_radius   # half way up the correction ramp
    fx, fy, torque, delta, vn, fn = ct.radial_joint(ex, ey, 0.0, 0.0, mid, 1e-3, True, jp)
    assert torque == pytest.approx(-0.5 * j.friction_coefficient * fn * j.bearing_radius)
    # friction switched off
    off = ct.joint_vector(replace_params(params, {"effects.joint_friction": False}))
    assert ct.radial_joint(ex, ey, 0.0, 0.0, 0.5, 1e-3, True, off)[2] == 0.0


def test_normal_force_direction_and_free_flight(params):
    jp = ct.joint_vector(params)
    c = params.joints.radial_clearance
    # journal offset toward +X beyond the clearance: the bearing is pushed toward +X (onto the journal)
    fx, fy, torque, delta, vn, fn = ct.radial_joint(c + 1e-6, 0.0, 0.0, 0.0, 0.0, 1e-3, True, jp)
    assert fx > 0 and abs(fy) < 1e-9 * fx and delta == pytest.approx(1e-6)
    # inside the clearance: nothing
    assert ct.radial_joint(0.5 * c, 0.0, 0.3, 0.0, 1.0, 1e-3, True, jp)[:3] == (0.0, 0.0, 0.0)
    # separating fast: the hysteresis term cannot pull (F_n >= 0)
    fx, fy, torque, delta, vn, fn = ct.radial_joint(c + 1e-7, 0.0, 10.0, 0.0, 0.0, 1e-3, True, jp)
    assert fn == 0.0 and vn < 0


def test_axial_contact_and_face_friction(params):
    jp = ct.joint_vector(params)
    j = params.joints
    rm = ct.face_friction_radius(j.annulus_inner_radius, j.closing_ring_radius)
    assert j.annulus_inner_radius < rm < j.closing_ring_radius
    d = 1e-6
    fz, torque, delta, rate = ct.axial_joint(1.0, j.axial_clearance + d, 0.0, 1.0, 1e-3, True, jp)
    assert fz == pytest.approx(-j.axial_stiffness * d) and delta == pytest.approx(d)
    assert torque == pytest.approx(-j.friction_coefficient * j.axial_stiffness * d * rm)
    # the right joint stops motion toward -Z and pushes back toward +Z
    fz, torque, delta, rate = ct.axial_joint(-1.0, -(j.axial_clearance + d), 0.0, -1.0, 1e-3, True, jp)
    assert fz == pytest.approx(j.axial_stiffness * d) and torque > 0
    assert ct.axial_joint(1.0, 0.5 * j.axial_clearance, 0.0, 1.0, 1e-3, True, jp)[0] == 0.0
    # the left joint does not stop -Z motion
    assert ct.axial_joint(1.0, -(j.axial_clearance + d), 0.0, 1.0, 1e-3, True, jp)[0] == 0.0


def test_ideal_joints_when_contact_is_switched_off(params):
    jp = ct.joint_vector(replace_params(params, {"effects.radial_contact": False, "effects.axial_contact": False}))
    fx, fy, *_ = ct.radial_joint(1e-7, -2e-7, 0.0, 0.0, 0.0, 1e-3, True, jp)
    assert fx == pytest.approx(ct.IDEAL_STIFFNESS * 1e-7) and fy == pytest.approx(-ct.IDEAL_STIFFNESS * 2e-7)
    assert ct.axial_joint(1.0, 1e-7, 0.0, 0.0, 1e-3, True, jp)[0] == pytest.approx(-ct.IDEAL_STIFFNESS * 1e-7)


def test_joint_viscous_damping_extension(params):
    assert ct.viscous_joint_torque(2.0, ct.joint_vector(params)) == 0.0
    ext = replace_params(params, {"extensions": {"joint_viscous_damping": {"enabled": True,
                                                                           "parameters": {"coefficient": 40.0}}}})
    assert ct.viscous_joint_torque(2.0, ct.joint_vector(ext)) == pytest.approx(-80.0)


def test_unlatched_contact_uses_current_rate_with_floor(params):
    jp = ct.joint_vector(params)
    assert ct.impact_velocity(0.5, True, 0.01, 1e-3) == 0.5
    assert ct.impact_velocity(0.5, False, -0.02, 1e-3) == pytest.approx(0.02)
    assert ct.impact_velocity(0.0, False, 1e-6, 1e-3) == 1e-3
    assert jp[ct.V_FLOOR] == params.joints.impact_velocity_floor
