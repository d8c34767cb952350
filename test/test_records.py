"""The compiled records (model/layout.py, model/records.py, solver/): each declared once, contiguous and
non-overlapping, and read back by name where the model's readers expose them."""
from __future__ import annotations

import numpy as np
import pytest

from shell_manipulator_sim.live import run_status
from shell_manipulator_sim.model import hydraulics as hy
from shell_manipulator_sim.model import records as rec
from shell_manipulator_sim.model.layout import Layout, field
from shell_manipulator_sim.model.simulation import SIGNAL_COLUMNS, SIGNAL_OUTPUTS, Simulator
from shell_manipulator_sim.params import load_params, replace_params
from shell_manipulator_sim.solver import problems as pb
from shell_manipulator_sim.solver import rkf45

LAYOUTS = {"header": rec.HEADER, "other_states": rec.OTHER_STATES, "outputs": rec.OUTPUTS, "latch": rec.LATCH,
           "stats": pb.STATS, "control": rkf45.CONTROL, "solver_latch": rkf45.SOLVER_LATCH}


@pytest.mark.parametrize("name", sorted(LAYOUTS))
def test_a_layout_is_contiguous_and_non_overlapping(name):
    layout = LAYOUTS[name]
    owner = np.full(layout.size, -1)
    end = 0
    for i, (f, offset) in enumerate(zip(layout.fields, layout.offsets)):
        assert offset == end, f"{name}.{f.name} starts at {offset}, the previous field ends at {end}"
        assert f.size >= 1
        assert np.all(owner[offset:offset + f.size] == -1), f"{name}.{f.name} overlaps"
        owner[offset:offset + f.size] = i
        assert getattr(layout.at, f.name) == offset and type(getattr(layout.at, f.name)) is int
        assert layout.names[layout.slice(f.name)] == f.elements
        end = offset + f.size
    assert end == layout.size == len(layout.names) and np.all(owner >= 0)
    assert len(set(layout.names)) == layout.size


def test_layout_refuses_a_name_twice_and_one_line_adds_a_field():
    with pytest.raises(ValueError, match="field name"):
        Layout("r", [field("a"), field("a", "x", "y")])
    with pytest.raises(ValueError, match="element name"):
        Layout("r", [field("a", "x"), field("b", "x")])
    grown = Layout("outputs", rec.OUTPUTS.fields + (field("valve_power"),))
    assert grown.size == rec.OUTPUTS.size + 1 and grown.at.valve_power == rec.OUTPUTS.size
    assert grown.names[:-1] == rec.OUTPUTS.names and grown.index("valve_power") == rec.OUTPUTS.size
    assert field("onset", size=3).elements == ("onset_0", "onset_1", "onset_2")


def test_the_solver_latch_begins_with_the_rhs_latch_and_the_header_keeps_its_length():
    assert rkf45.SOLVER_LATCH.fields[:len(rec.LATCH.fields)] == rec.LATCH.fields
    assert rkf45.L.rate == rec.LATCH_AT.rate and rkf45.L.flag == rec.LATCH_AT.flag
    assert rec.HEADER.size == 16                       # the linear test problem's matrix starts there
    p = pb.linear_problem(np.eye(2))
    assert p.size == rec.HEADER.size + 4 and p[rec.H.n_body] == 2 and p[rec.H.kind] == pb.KIND_LINEAR


@pytest.fixture(scope="module")
def run():
    params = replace_params(load_params(), {"effects.flexible_frame": False})
    sim = Simulator(params)
    return sim, sim.advance(0.05)


def test_output_names_are_what_the_readers_expose(run):
    sim, result = run
    assert result.aux.shape[1] == rec.OUTPUTS.size == sim.integrator.aux.size
    for i, name in enumerate(rec.OUTPUTS.names):
        np.testing.assert_array_equal(result.column(name), result.aux[:, i])
    assert set(SIGNAL_OUTPUTS.values()) <= set(rec.OUTPUTS.names)
    for key, name in SIGNAL_OUTPUTS.items():
        assert SIGNAL_COLUMNS[key] == rec.OUTPUTS.index(name)
        np.testing.assert_array_equal(result.signals[key], result.column(name))
    assert result.state_names[-rec.OTHER_STATES.size:] == list(rec.OTHER_STATES.names)
    assert result.states.shape[1] == len(result.state_names) == 2 * sim.model.n_q + rec.OTHER_STATES.size
    assert sim.model.P.size == rec.HEADER.size and sim.integrator.stats.size == pb.STATS.size
    assert sim.integrator.ctl.size == rkf45.CONTROL.size and sim.integrator.latch.size == rkf45.SOLVER_LATCH.size
    # the simulator node's status reads the current step from the control record
    step = run_status.model_values(sim, {"left": 0, "right": 0})["solver_step_s"]
    assert step == sim.integrator.ctl[rkf45.C.h] and 0.0 < step <= sim.model.params.solver.max_step


def test_outputs_land_in_their_named_fields(run):
    """The kernel writes each field where the layout says: the cylinder force from the chamber pressures and
    the friction read back by name, the radial gap from the eccentricity, states where the state names say."""
    sim, result = run
    m = sim.model
    c = result.column
    force = np.array([hy.cylinder_force.py_func(a, b, f, m.hv) for a, b, f in zip(c("p_A"), c("p_B"), c("F_f"))])
    np.testing.assert_allclose(c("F_C"), force, rtol=1e-12, atol=1e-9)
    for side in ("left", "right"):
        ecc = np.hypot(c(f"e_{side}_x"), c(f"e_{side}_y"))
        np.testing.assert_allclose(c(f"gap_{side}"), ecc - m.jp[sim_clearance_index()], rtol=0, atol=1e-15)
    assert np.all(c("ok") == 1.0)
    # states and outputs through their two layouts: the rigid frame's encoder angle is its coordinate theta,
    # the chamber pressures (valve drive) are states
    for output, state in (("theta", "theta"), ("theta_rate", "theta_rate"), ("p_A", "p_A"), ("p_B", "p_B")):
        np.testing.assert_array_equal(c(output), result.state(state))


def sim_clearance_index() -> int:
    from shell_manipulator_sim.model import contact as ct

    return ct.CLEARANCE
