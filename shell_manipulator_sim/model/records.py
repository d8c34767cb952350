"""The records of the compiled manipulator model, each declared once (`layout.Layout`).

* `HEADER` (P): what kind of problem, how it is driven, the body's size; the solver's linear test problem
  puts its matrix after it (solver/problems.py).
* `OTHER_STATES`: the states after the coordinates and their rates (at offset 2 n_q of y).
* `OUTPUTS` (aux): written at every evaluation of the right-hand side; the solver latches contacts on the
  gaps and gap rates, `SimulationResult.column` reads any output by its name.
* `LATCH`: per contact the latched onset rate and the in-contact flag (set by the solver, read by the RHS).

The kernels index them through the offset tuples `H`, `X`, `OUT`, `LATCH_AT` (plain ints, frozen by numba).
"""
from __future__ import annotations

from .layout import Layout, field

N_CONTACTS = 4                      # radial left, radial right, axial left, axial right
CONTACT_NAMES = ("left radial", "right radial", "left axial", "right axial")
CONTACT_KEYS = ("left", "right", "axial_left", "axial_right")    # element-name suffixes, same order
KIND_MANIPULATOR = 0
DRIVE_VALVE, DRIVE_PRESSURE = 0, 1
FEEDBACK_ENCODER, FEEDBACK_PISTON = 0, 1   # what the valve controller feeds back (rigid: encoder, flexible: piston)


def _per_contact(name: str) -> tuple[str, ...]:
    return tuple(f"{name}_{key}" for key in CONTACT_KEYS)


HEADER = Layout("header", [
    field("kind"),                  # KIND_MANIPULATOR or the solver's test problems
    field("drive"),                 # DRIVE_VALVE or DRIVE_PRESSURE
    field("gravity"),               # m/s^2, 0 with effects.gravity off
    field("n_body"),                # body coordinates (n_q = n_body + 3 with the support)
    field("acceleration_filter"),   # s, tau_a of the piston-acceleration estimate
    field("settle_time"),           # s, contact statistics "after actuation" start here
    field("n_contacts"),            # contacts the solver latches
    field("pin_nominal"),           # m, nominal pin length at the initial angle (piston feedback)
    field("feedback"),              # FEEDBACK_ENCODER or FEEDBACK_PISTON
    field("reserved", size=7),      # keeps the header 16 long (the linear problem's matrix follows)
])

OTHER_STATES = Layout("other_states", [
    field("p_A"), field("p_B"), field("spool"), field("spool_rate"),
    field("friction_z"), field("friction_h"), field("friction_F_v"),    # friction.N_FRICTION_STATES, in order
    field("piston_velocity_filter"), field("controller_integral"),
])

OUTPUTS = Layout("outputs", [
    field("theta"), field("theta_rate"), field("x_p"), field("v_p"), field("p_A"), field("p_B"),
    field("F_C"), field("F_f"),
    field("joint_left", "F_left_x", "F_left_y", "F_left_z", "torque_left"),
    field("joint_right", "F_right_x", "F_right_y", "F_right_z", "torque_right"),
    field("eccentricity_left", "e_left_x", "e_left_y", "e_left_z"),
    field("eccentricity_right", "e_right_x", "e_right_y", "e_right_z"),
    field("gap", *_per_contact("gap")),
    field("gap_rate", *_per_contact("gap_rate")),
    field("normal_force", "F_n_left", "F_n_right"),
    field("spool"), field("command"), field("theta_ref"), field("Q_A"), field("Q_B"),
    field("strain_beam1"), field("strain_beam2"), field("tip_deflection"), field("tip_velocity"),
    field("piston_acceleration"),
    field("tilt", "tilt_left", "tilt_right"),
    field("tilt_moment", "tilt_moment_left", "tilt_moment_right"),
    field("ok"),
])

LATCH = Layout("latch", [field("rate", *_per_contact("rate")), field("flag", *_per_contact("flag"))])

H = HEADER.at
X = OTHER_STATES.at
OUT = OUTPUTS.at
LATCH_AT = LATCH.at


def state_names(body_names: tuple[str, ...]) -> list[str]:
    """Names of the state vector: body coordinates, support, their rates, then `OTHER_STATES`."""
    coords = list(body_names) + ["support_x", "support_y", "support_z"]
    return coords + [f"{c}_rate" for c in coords] + list(OTHER_STATES.names)
