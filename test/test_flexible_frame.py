"""The flexible welded frame (model/flexible_frame.py) in the assembled rig model: FE model, reduction, statics,
energy, strain, geometric stiffening, convergence in the number of modes, published outputs."""
from __future__ import annotations

import math

from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import eigh

from shell_manipulator_sim.io.bags import read_signals
from shell_manipulator_sim.model import flexible_frame as ff
from shell_manipulator_sim.model import flexible_frame_fe as fe_model
from shell_manipulator_sim.model import flexible_frame_reduction as ffr
from shell_manipulator_sim.model import frame as fr
from shell_manipulator_sim.model.simulation import Simulator, simulate, write_simulation_bag
from shell_manipulator_sim.model.build import energy_terms
from shell_manipulator_sim.params import load_params, replace_params


@pytest.fixture(scope="module")
def params():
    # the physics of the flexible frame against the FE and the figures measured on the reconstruction
    # (config/rig_reconstruction.yaml: lowest mode 15-21 Hz, tilt springs engaged at 0.1 mm, locked loads
    # 1755 / 572 N); the seed-calibrated defaults' softer tilt springs and shorter bearings move those
    # figures (linear-tilt lowest mode 10.5 Hz, no tilt moment within the free play at 0.1 mm), not the physics
    reconstruction = Path(__file__).resolve().parent.parent / "config" / "rig_reconstruction.yaml"
    return load_params(reconstruction, [("effects.flexible_frame", True)])


@pytest.fixture(scope="module")
def reduced(params):
    return ffr.reduced_frame(params)


def local(params, x, y):
    """Global X-Y components at the initial angle -> frame-local."""
    th = params.motion.initial_angle
    c, s = math.cos(th), math.sin(th)
    return np.array([c * x + s * y, -s * x + c * y])


TILT_MODELS = {"locked": {"joints.tilt_model": "locked"},
               "free": {"joints.tilt_model": "free"},
               "free_play": {"joints.tilt_model": "compliant", "joints.tilt_free_play": True},
               "linear": {"joints.tilt_model": "compliant", "joints.tilt_free_play": False}}


def with_tilt(params, tilt, **extra):
    return replace_params(params, {**TILT_MODELS[tilt], **extra})


def fe_rigid_mode_count(tilt) -> int:
    """Zero-stiffness modes of the unsupported FE frame: X, Y, Z, theta, plus the two tilts about X and Y
    unless the bearings hold them (locked, or linear springs to ground; the free-play springs are not in K)."""
    return 4 if tilt in ("locked", "linear") else 6


def test_fe_frame_has_the_rigid_frames_mass_and_inertia(params):
    fe = fe_model.frame_fe(params)
    rigid = fr.frame_properties(replace_params(params, {"effects.flexible_frame": False}))
    mass, first, second = fe.mass_properties
    assert mass == pytest.approx(rigid.mass, rel=1e-12)
    assert np.allclose(first / mass, rigid.centre_of_mass, atol=1e-9)
    # the FE adds the sections' own rotary inertia (rho I per length), ~2e-4 of J_axis
    assert second[0, 0] + second[1, 1] == pytest.approx(rigid.axis_inertia, rel=1e-3)
    # rigid-body modes X, Y, Z, theta carry no strain energy (whatever holds the hub tilts)
    for tilt in TILT_MODELS:
        fe_t = fe_model.frame_fe(with_tilt(params, tilt))
        assert np.abs(fe_t.stiffness @ fe_t.rigid_modes).max() < 1e-6 * np.abs(fe_t.stiffness).max(), tilt


@pytest.mark.parametrize("tilt", list(TILT_MODELS))
def test_reduced_frequencies_match_the_fe_eigenvalues(params, tilt):
    """Craig-Bampton + mean axes: the kept modes are the FE frame's free modes, per bearing tilt model (the
    frame's rigid tilts about X, Y are zero-frequency modes of the reduced body unless the bearings hold them)."""
    p = with_tilt(params, tilt)
    reduced = ffr.reduced_frame(p)
    fe = reduced.fe
    assert (fe.n_dof == 488) == (tilt == "locked")                 # the 4 hub tilt DOFs exist unless locked
    nr = fe_rigid_mode_count(tilt)
    w2 = eigh(fe.stiffness, fe.mass, eigvals_only=True, subset_by_index=[0, nr + 11])
    assert np.all(np.abs(w2[:nr]) < 1e-6 * w2[nr])                # the rigid modes of this support
    exact = np.sqrt(w2[nr:]) / (2 * np.pi)
    model = reduced.frequencies / (2 * np.pi)
    zero = nr - ff.N_RIGID                                         # rigid tilts left among the modes
    assert np.all(model[:zero] < 1e-3) and model[zero] > 10.0, model[:zero + 1]
    elastic = model[zero:]
    assert elastic[0] > 15.0                                       # the frame's lowest mode: 15-21 Hz
    assert np.allclose(elastic[:8], exact[:8], rtol=5e-3), (elastic[:8], exact[:8])
    assert np.all(elastic[:8] >= exact[:8] * (1 - 1e-9))           # Rayleigh-Ritz: from above
    # modes faster than 4 maximum steps (of the flexible frame) per period are dropped (and only those)
    limit = ffr.MODE_STEP_LIMIT / (2 * np.pi * p.solver.flexible_max_step)
    assert model.max() <= limit and all(f > limit for f in reduced.dropped_hz)
    # mean axes: the modes carry no momentum (block-diagonal mass matrix)
    m_red = reduced.shapes.T @ fe.mass @ reduced.shapes
    assert np.abs(m_red - np.eye(reduced.n_modes)).max() < 2e-8    # round-off of the generalised eigh
    assert np.abs(fe.rigid_modes.T @ fe.mass @ reduced.shapes).max() < 1e-9
    # the reduced tilt rows are the hubs' FE tilts (zero when locked)
    assert np.allclose(reduced.tilt_rows[1], fe.tilt_rows("right_bearing") @ reduced.shapes)
    assert (np.abs(reduced.tilt_rows).max() == 0.0) == (tilt == "locked")


def rigid_body_statics(fe, params):
    """Journal and cylinder forces on the frame from the 6 rigid-body equilibrium equations alone (forces and
    moments about the origin; gravity acts at the FE frame's centre of mass): determinate with free tilts."""
    th = params.motion.initial_angle
    g = params.environment.gravity
    gravity = np.array([-g * math.sin(th), -g * math.cos(th), 0.0])      # frame-local, per unit mass
    mass, first, _ = fe.mass_properties
    cylinder = fe_model.cylinder_direction(params)
    columns = []
    for name, direction in (("left_bearing", (1, 0, 0)), ("left_bearing", (0, 1, 0)), ("left_bearing", (0, 0, 1)),
                            ("right_bearing", (1, 0, 0)), ("right_bearing", (0, 1, 0)), ("cylinder_B", cylinder)):
        d = np.asarray(direction, float)
        columns.append(np.concatenate([d, np.cross(fe.point_position(name), d)]))
    rhs = -np.concatenate([mass * gravity, np.cross(first, gravity)])
    return np.linalg.solve(np.column_stack(columns), rhs)


def test_free_tilts_make_the_journal_loads_those_of_rigid_body_statics(params):
    """Free hub tilts: 6 rigid modes, 6 support reactions -> statically determinate: the FE journal loads are
    the rigid-body statics of the frame (the reference's W/2 ~ 1.12 kN on the right, §7.5), whatever the
    frame's stiffness; with locked tilts they depend on it (the split comes from the elasticity)."""
    loads = {}
    for tilt in ("free", "locked"):
        for shear in (1.0, 0.5):
            p = with_tilt(params, tilt)
            p = replace_params(p, {"structure.material.shear_modulus": shear * p.structure.material.shear_modulus})
            s = fe_model.static_journal_loads(p)
            loads[tilt, shear] = np.concatenate([s["left"], s["right"][:2], [s["cylinder_force"]]])
    p = with_tilt(params, "free")
    statics = rigid_body_statics(fe_model.frame_fe(p), p)
    scale = np.abs(statics).max()
    for shear in (1.0, 0.5):
        assert np.allclose(loads["free", shear], statics, atol=1e-6 * scale), (loads["free", shear], statics)
    weight = fe_model.frame_fe(p).mass_properties[0] * p.environment.gravity
    assert np.linalg.norm(statics[3:5]) == pytest.approx(weight / 2, rel=0.01)   # hubs symmetric about G in z
    # locked: the torsionally softer frame hands more of the moment to the journal forces
    locked_right = {shear: np.linalg.norm(loads["locked", shear][3:5]) for shear in (1.0, 0.5)}
    assert locked_right[0.5] > locked_right[1.0] * 1.02
    # the cylinder force comes from the moment about the hub axis alone: the same for every tilt model
    assert loads["locked", 1.0][5] == pytest.approx(statics[5], rel=1e-6)


def test_tilt_stiffness_moves_the_load_split_monotonically_from_free_to_locked(params):
    """Linear bearing tilt springs: the right journal load falls monotonically from the free-tilt value to the
    locked one as the stiffness grows; the limits are the free and the locked frames."""
    def right(p):
        return np.linalg.norm(fe_model.static_journal_loads(p)["right"])

    free, locked = right(with_tilt(params, "free")), right(with_tilt(params, "locked"))
    stiffnesses = 10.0 ** np.arange(1, 12, 2)
    loads = np.array([right(with_tilt(params, "linear", **{"joints.tilt_stiffness": k})) for k in stiffnesses])
    assert free > 1.5 * locked
    assert np.all(np.diff(loads) < 0.0), loads
    assert loads[0] == pytest.approx(free, rel=1e-3) and loads[-1] == pytest.approx(locked, rel=1e-3)
    assert locked < right(with_tilt(params, "linear")) < free       # the default 2e5 N m/rad: in between


def test_bearing_tilt_moment_has_free_play_of_2c_over_L(params):
    """Free play: no moment while the hub tilt is within 2 c / L; beyond, -k (|a| - 2c/L) along -a. Checked on
    the spring law, in the FE statics (a clearance whose play exceeds the free-tilt sag gives the free-tilt
    loads) and in the compiled right-hand side at the initial state."""
    j = params.joints
    p = with_tilt(params, "free_play")
    springs = fe_model.tilt_springs(p)
    play = 2.0 * j.radial_clearance / j.contact_length
    assert springs.free_play == pytest.approx(play) and springs.stiffness == j.tilt_stiffness
    direction = np.array([0.6, -0.8])
    assert np.all(springs.moment(0.999 * play * direction) == 0.0)
    assert np.allclose(springs.moment(3.0 * play * direction), -j.tilt_stiffness * 2.0 * play * direction)
    # statics: free tilts sag the hubs by ~5e-3 rad under gravity (> 2c/L = 1.25e-3 at c = 25 um)
    free = fe_model.static_journal_loads(with_tilt(params, "free"))
    fe, u = free["fe"], free["displacement"]
    sag = max(np.linalg.norm(fe.tilt_rows(h) @ u) for h in ("left_bearing", "right_bearing"))
    assert sag > 3 * play
    wide = fe_model.static_journal_loads(with_tilt(params, "free_play", **{
        "joints.radial_clearance": 1.05 * sag * j.contact_length / 2.0}))
    assert np.allclose(wide["right"], free["right"], rtol=1e-9) and np.allclose(wide["left"], free["left"], rtol=1e-9)
    tight = fe_model.static_journal_loads(p)
    linear = fe_model.static_journal_loads(with_tilt(params, "linear"))
    r = {k: np.linalg.norm(v["right"]) for k, v in (("free", free), ("tight", tight), ("linear", linear))}
    assert r["linear"] < r["tight"] < r["free"], r               # the play lets the hubs tilt further first
    # compiled RHS at the static initial state: moment k (|a| - a0) on the modal forces (R^T M)
    red = ffr.reduced_frame(p)
    bv = ffr.flexible_frame_vector(p, red)
    q = ffr.initial_coordinates(p, red)
    for scale, engaged in ((1.0, True), (0.5 * play / sag, False)):
        y = q.copy()
        y[ff.N_RIGID:] *= scale
        for side in range(2):
            W = np.zeros((1, y.size))
            tilt, moment = ff.flex_tilt_spring(y, bv, side, W, 0)
            a = red.tilt_rows[side] @ y[ff.N_RIGID:]
            assert tilt == pytest.approx(np.linalg.norm(a), rel=1e-12)
            expected = springs.moment(a)
            assert moment == pytest.approx(np.linalg.norm(expected), rel=1e-9, abs=1e-12)
            assert np.allclose(W[0, ff.N_RIGID:], red.tilt_rows[side].T @ expected, atol=1e-12)
            assert (moment > 0.0) == engaged and (tilt > play) == engaged


def test_clearances_share_one_reduction_with_their_own_free_play(params):
    """The reduction does not depend on the clearance (the free-play springs act in the right-hand side only):
    a reduction made cold at 0.5 mm equals the one reused from 0.025 mm, each run keeps its own 2c/L, and a
    run with the reused reduction is bit for bit the run with a fresh one."""
    from shell_manipulator_sim.model.simulation import simulate

    small = with_tilt(params, "free_play")
    wide = replace_params(small, {"joints.radial_clearance": 0.5e-3})
    ffr._REDUCED.clear()
    cold = ffr.reduced_frame(wide)
    ffr._REDUCED.clear()
    ffr.reduced_frame(small)
    reused = ffr.reduced_frame(wide)
    assert len(ffr._REDUCED) == 1 and reused.frequencies is ffr.reduced_frame(small).frequencies
    np.testing.assert_array_equal(cold.frequencies, reused.frequencies)
    np.testing.assert_array_equal(cold.tilt_rows, reused.tilt_rows)
    play = 2.0 * 0.5e-3 / params.joints.contact_length
    assert reused.fe.tilt.free_play == pytest.approx(play) and reused.info["tilt_free_play_rad"] == pytest.approx(play)
    np.testing.assert_array_equal(ffr.flexible_frame_vector(wide, reused), ffr.flexible_frame_vector(wide, cold))
    np.testing.assert_array_equal(ffr.initial_coordinates(wide, reused), ffr.initial_coordinates(wide, cold))
    run = simulate(wide, 0.25)
    ffr._REDUCED.clear()
    fresh = simulate(wide, 0.25)
    np.testing.assert_array_equal(run.states, fresh.states)


_HELD: dict = {}


def hold(params, tilt=None):
    """The frame held at the initial angle (ideal joints, heavy modal damping so that it settles); tilt: a
    TILT_MODELS key, None for the configured model. Cached: the runs are shared by the tests."""
    if tilt not in _HELD:
        p = replace_params(params if tilt is None else with_tilt(params, tilt), {
            "effects.cylinder_inertia": False, "effects.support_compliance": False,
            "effects.radial_contact": False, "effects.axial_contact": False,
            "motion.settle_time": 100.0, "structure.modal_damping_ratio": 0.3})
        _HELD[tilt] = p, simulate(p, duration=0.8, output_rate=2000.0)
    return _HELD[tilt]


@pytest.fixture(scope="module")
def held(params):
    return hold(params)


@pytest.mark.parametrize("tilt", [None, "free", "locked"])
def test_static_journal_loads_and_deflection_match_the_fe_static_solution(params, tilt):
    """The simulated frame at rest against the FE static solution with the same bearing tilt model (free-play
    springs solved by Newton in the FE, applied in the compiled right-hand side)."""
    p, r = hold(params, tilt)
    keep = r.t > 0.5
    static = fe_model.static_journal_loads(p)
    for side in ("left", "right"):
        sim = local(p, r.signals[f"contact_{side}_x"][keep].mean(), r.signals[f"contact_{side}_y"][keep].mean())
        expected = static[side][:2]
        assert np.linalg.norm(sim - expected) < 0.005 * np.linalg.norm(expected), side
    assert r.signals["cylinder_force"][keep].mean() == pytest.approx(static["cylinder_force"], rel=2e-3)
    # the static equilibrium of the FE solution: journal and cylinder forces carry the weight (the bearings'
    # tilt moments make no force); the cylinder's small Z component goes to the left journal's axial stop
    e = fe_model.cylinder_direction(p)
    weight = static["fe"].mass_properties[0] * p.environment.gravity * np.array([0.0, 1.0, 0.0])  # +y at -180 deg
    assert np.allclose(static["left"] + static["right"] + static["cylinder_force"] * e + weight, 0.0,
                       atol=1e-6 * np.linalg.norm(weight))
    w = np.linalg.norm(weight)
    right = np.linalg.norm(static["right"])
    tilt_model = p.joints.tilt_model
    if tilt_model == "free":        # determinate: the rigid-body split, W/2 on the right
        assert right == pytest.approx(w / 2, rel=0.01)
        assert np.abs(r.column("tilt_moment_right")).max() == 0.0
    elif tilt_model == "locked":    # the bearings take moments: the right journal carries less than W/2
        assert right < 0.35 * w
        # the tilt-locked frame of the first flexible version: y loads 1755 / 572 N (sim), FE 1754.7 / 572.1 N
        assert abs(static["left"][1]) == pytest.approx(1755.0, rel=2e-3)
        assert abs(static["right"][1]) == pytest.approx(572.0, rel=2e-3)
    else:                           # compliant: in between; the reported moment is the spring's
        locked = np.linalg.norm(fe_model.static_journal_loads(with_tilt(params, "locked"))["right"])
        assert locked * 1.05 < right < 0.97 * w / 2
        tilt = r.column("tilt_right")[keep].mean()
        springs = fe_model.tilt_springs(p)
        expected = springs.stiffness * max(tilt - springs.free_play, 0.0)
        assert tilt > springs.free_play
        assert r.column("tilt_moment_right")[keep].mean() == pytest.approx(expected, rel=1e-3)
        fe, u = static["fe"], static["displacement"]
        assert tilt == pytest.approx(np.linalg.norm(fe.tilt_rows("right_bearing") @ u), rel=5e-3)
    fe, u = static["fe"], static["displacement"]
    lever = fe.point_position("tip")[0] - fe.point_position("left_bearing")[0]
    tip_fe = (fe.point_rows("tip") @ u)[1] - (fe.point_rows("left_bearing") @ u)[1] - (fe.rotation_rows("left_bearing") @ u)[2] * lever
    assert r.signals["tip_deflection"][keep].mean() == pytest.approx(tip_fe, rel=2e-3)
    assert 0.5e-3 < tip_fe < 3e-3          # the loaded frame sags at the tip: 0.86 mm locked, 2.0 mm free tilts


def _gauge_moment(fe, u, gauge):
    """Bending moment about the element e3 axis at a gauge node from the element end forces K_e u_e."""
    node = fe.node[gauge]
    full = fe.transform @ u
    moments = []
    for el in fe.elements:
        if node not in (el.a, el.b):
            continue
        k, _, _, _ = fe_model.element_matrices(el.length, fe.element_data)
        T = np.kron(np.eye(4), el.axes)
        f = k @ (T @ np.concatenate([full[6 * el.a:6 * el.a + 6], full[6 * el.b:6 * el.b + 6]]))
        # end moment r3: at the b end it is the internal moment, at the a end its negative
        moments.append(f[11] if el.b == node else -f[5])
    return float(np.mean(moments))


def test_strain_is_gauge_distance_times_curvature(held):
    p, r = held
    keep = r.t > 0.5
    static = fe_model.static_journal_loads(p)
    fe, u = static["fe"], static["displacement"]
    d = p.structure.strain_gauge.distance
    ei = p.structure.material.youngs_modulus * p.structure.section.inertia_in_plane
    for k, gauge in enumerate(("gauge_1", "gauge_2")):
        curvature = _gauge_moment(fe, u, gauge) / ei                  # M / EI, from the element forces
        sim = r.signals[f"strain_beam{k + 1}"][keep].mean()
        assert sim == pytest.approx(-d * curvature, rel=5e-3), gauge  # lower fibre y = +d
    # sagging arm: the lower side of beam 1 is compressed, tens of microstrain
    assert -1e-4 < r.signals["strain_beam1"][keep].mean() < -2e-5
    doubled = simulate(replace_params(p, {"structure.strain_gauge.distance": 2 * d}), 0.02)
    assert doubled.signals["strain_beam1"][0] == pytest.approx(2 * r.signals["strain_beam1"][0], rel=1e-9)


def test_geometric_stiffness_gives_the_fe_prestress_frequencies(params, reduced):
    """A uniform pull along the arms (frame x) stiffens the frame as the prestressed FE model (K + f K_G)."""
    fe = reduced.fe
    cons = fe_model.installed_constraints(fe, params)
    f = 400.0                                                    # m/s^2: a large load to see the shift
    u_x, _ = fe_model.supported_static(fe, cons, fe.mass @ fe.rigid_modes[:, 0], free_play=False)
    kg = fe_model.geometric_stiffness(fe, fe_model.axial_forces(fe, u_x))
    tilt = {ff.TILT_NONE: "locked", ff.TILT_LINEAR: "linear" if fe.tilt.stiffness > 0 else "free",
            ff.TILT_FREE_PLAY: "free_play"}[fe.tilt.mode]
    nr = fe_rigid_mode_count(tilt)
    zero = nr - ff.N_RIGID
    w_fe = np.sqrt(eigh(fe.stiffness + f * kg, fe.mass, eigvals_only=True, subset_by_index=[nr, nr + 5]))
    w0 = np.sqrt(eigh(fe.stiffness, fe.mass, eigvals_only=True, subset_by_index=[nr, nr + 5]))
    w_red = np.sqrt(np.linalg.eigvalsh(np.diag(reduced.frequencies ** 2) + f * reduced.stiffening_x))[zero:zero + 6]
    shift_fe, shift_red = w_fe / w0 - 1.0, w_red / reduced.frequencies[zero:zero + 6] - 1.0
    assert np.abs(shift_fe).max() > 0.01                          # the load is large enough to matter
    assert np.allclose(shift_red, shift_fe, atol=0.1 * np.abs(shift_fe).max())
    zero = ffr.reduced_frame(replace_params(params, {"effects.dynamic_stiffening": False}))
    assert np.all(zero.stiffening_x == 0.0) and np.all(zero.stiffening_centrifugal == 0.0)
    assert np.abs(reduced.stiffening_centrifugal).max() > 0.0


CONSERVATIVE = {"joints.restitution": 1.0, "effects.joint_friction": False, "effects.cylinder_friction": False,
                "hydraulics.support_damping_ratio": 0.0, "hydraulics.leakage_coefficient": 0.0,
                "motion.controller.position_gain": 0.0, "motion.controller.velocity_feedforward": 0.0,
                "effects.varying_oil_mass": False, "structure.modal_damping_ratio": 0.0,
                "solver.rtol": 1e-8, "solver.atol_position": 1e-11, "solver.atol_velocity": 1e-9,
                "solver.atol_pressure": 0.1, "solver.max_step": 2e-5, "solver.flexible_max_step": 2e-5,
                "solver.atol_modal_velocity": 1e-9}


# Bounds of the chaotic figures below from an 8-member ensemble per case (studies/ensemble.py: initial state and
# first step perturbed at the integration tolerance; the runs differ like those of two CPUs): energy drift
# max |E - E0| 1.1e-4..3.3e-4 J with stiffening, 2e-6..3e-5 J without (free play, c = 0.1 mm); the right tilt
# spring at c = 0.1 mm: peak moment 92..146 N m, time inside the free play 63..69 %, mean |moment| 11..16 N m
# (one run read 89 N m on this CPU and 100+ on another: a single trajectory's peak is no test).
ENERGY_DRIFT_J = {True: 1e-3, False: 1e-4}


@pytest.mark.parametrize("stiffening, tilt, clearance", [(False, "free_play", 100e-6), (True, "free_play", None),
                                                         (False, "locked", None), (False, "free", None)])
def test_energy_is_conserved_without_damping_and_friction(params, stiffening, tilt, clearance):
    """Valve closed, elastic contacts, no damping: kinetic + gravity + contact + support + oil + frame strain
    (incl. the free-play tilt springs, flex_tilt_energy) energy is constant. The frame-acceleration part of the
    stiffening is not a potential: a looser bound. At c = 0.1 mm the free play (5e-3 rad) is about the hubs'
    static tilt: they swing in and out of it."""
    extra = {} if clearance is None else {"joints.radial_clearance": clearance}
    p = with_tilt(params, tilt, **CONSERVATIVE, **extra, **{"effects.dynamic_stiffening": stiffening})
    sim = Simulator(p, output_rate=2000.0)
    r = sim.advance(0.2)
    terms = np.array([energy_terms(sim.model, t, y) for t, y in zip(r.t, r.states)])
    total = terms.sum(axis=1)
    assert terms[:, 5].max() - terms[:, 5].min() > 0.1           # the frame's strain energy moves (J)
    if tilt == "free_play":      # the tilt springs store energy and exchange it
        bv = sim.model.bv
        spring = np.array([ff.flex_tilt_energy(y, bv) for y in r.states])
        assert spring.max() > 1e-2 and spring.max() - spring.min() > 1e-2, (spring.min(), spring.max())
        if clearance is not None:
            tilt_right = r.column("tilt_right")
            assert tilt_right.min() < fe_model.tilt_springs(p).free_play < tilt_right.max()
            # in and out of the free play: zero moment inside it, the spring's moment beyond it
            moment = r.column("tilt_moment_right")
            free = float(np.mean(moment == 0.0))
            assert 0.5 < free < 0.85 and moment.max() > 50.0 and np.abs(moment).mean() > 5.0, (free, moment.max())
    assert r.stats["impacts"]["left"] + r.stats["impacts"]["right"] >= 10
    assert np.abs(total - total[0]).max() < ENERGY_DRIFT_J[stiffening]


def test_results_converge_as_modes_per_beam_go_from_2_to_4(params):
    runs = {m: simulate(replace_params(params, {"structure.modes_per_beam": m}), 0.6) for m in (2, 3, 4)}
    # more modes per beam enrich the basis (a few more of its modes are then above the step limit and dropped)
    assert runs[2].stats["elastic_modes"] < runs[3].stats["elastic_modes"] <= runs[4].stats["elastic_modes"]
    keep = runs[4].t >= 0.2
    for key in ("strain_beam1", "tip_deflection"):
        ref = runs[4].signals[key][keep]
        scale = np.sqrt(np.mean(ref ** 2))
        diff = {m: np.sqrt(np.mean((runs[m].signals[key][keep] - ref) ** 2)) / scale for m in (2, 3)}
        assert diff[3] < diff[2] < 0.01, (key, diff)


@pytest.fixture(scope="module")
def luffing(params):
    return simulate(params)


def test_luffing_publishes_strain_tip_and_loci(luffing, params, tmp_path):
    r = luffing
    after = r.t >= params.motion.settle_time
    s1 = r.signals["strain_beam1"]
    assert np.all(np.isfinite(s1)) and 1e-5 < np.abs(s1).max() < 5e-4
    assert np.abs(r.signals["strain_beam2"]).max() > 1e-6
    assert 1e-4 < np.abs(r.signals["tip_deflection"]).max() < 5e-3
    assert np.abs(r.signals["tip_velocity"]).max() > 1e-3
    # the tip of beam 4 swings 55 deg on a 0.6 m radius: chord 2 r sin(27.5 deg)
    chord = np.hypot(r.derived["tip_x"][-1] - r.derived["tip_x"][0], r.derived["tip_y"][-1] - r.derived["tip_y"][0])
    radius = params.structure.cross_beam_x - params.structure.tail_beam_length
    assert chord == pytest.approx(2 * radius * math.sin(params.motion.swing_angle / 2), rel=0.01)
    # the two hubs turn differently (the frame twists); the encoder is on hub 2
    assert np.abs(r.derived["hub_angle_left"] - r.signals["hub_angle"]).max() > 1e-4
    # bearing-centre loci: the left joint stays in contact (seed), |e| = c + penetration
    ecc = np.hypot(r.signals["eccentricity_left_x"], r.signals["eccentricity_left_y"])[after]
    assert np.all(ecc > params.joints.radial_clearance)
    assert r.stats["contact_fraction_after_actuation"]["left"] == 1.0
    assert r.stats["frame"] == "flexible" and r.stats["elastic_modes"] >= 10
    bag = tmp_path / "flex"
    write_simulation_bag(bag, r)
    back = read_signals(bag, "sim", ["strain_beam1", "tip_deflection"], required=True)
    assert np.allclose(back["strain_beam1"].values, s1)


def test_dynamic_stiffening_is_small_at_the_rigs_speeds(luffing, params):
    """theta' <= 1.5 rad/s against modes >= 17 Hz: the zero-order model differs by well under 1 %."""
    zero = simulate(replace_params(params, {"effects.dynamic_stiffening": False}), 1.0)
    n = zero.t.size
    for key in ("tip_deflection", "strain_beam1"):
        ref = luffing.signals[key][:n]
        diff = np.abs(zero.signals[key] - ref).max() / np.abs(ref).max()
        assert 0.0 < diff < 0.01, (key, diff)


def test_pressure_driven_replay_reproduces_the_valve_run(luffing, params):
    """The seed's set-up (measured pressures in) on the flexible frame; the simulator node's stepping API."""
    from shell_manipulator_sim.model.simulation import PressureInput

    r = luffing
    inputs = PressureInput(r.t, r.signals["pressure_rodless"], r.signals["pressure_rod"])
    sim = Simulator(params, inputs)
    chunks = [sim.advance(to) for to in (0.3, 0.3, 0.7)]
    angle = np.concatenate([c.signals["hub_angle"] for c in chunks])
    strain = np.concatenate([c.signals["strain_beam1"] for c in chunks])
    n = angle.size
    assert chunks[1].t.size == 0 and n == 701
    assert np.degrees(np.abs(angle - r.signals["hub_angle"][:n])).max() < 0.05
    assert np.abs(strain - r.signals["strain_beam1"][:n]).max() < 0.05 * np.abs(r.signals["strain_beam1"][:n]).max()
