# Rig terms of an industrial rotary vane actuator on a fleet logger (no torque cell), imported with
# msg_configs/imports/rotary_vane.yaml (rig/fleet.py rotary_vane_logs writes logs in its format). The shaft turns
# its own inertia (vane, shaft, the mounted arm) through a gear stage of 40 teeth; nothing measures the torque it
# delivers. About the shaft (motion: rotary; SI: rad, N m, kg m^2, m^3/rad):
#   J theta'' = D_A p_A - D_B p_B - T_f - T_0
# so the balance weighs the pressure torque against inertia and friction only:
#   * it determines the friction T_f and the inertia J (from the angle's accelerations) relative to the pressure
#     torque: in units of D x the gauges' pressure scale (an unknown gauge scale makes them relative, and so is
#     every figure derived from them);
#   * it cannot determine the displacement D itself (T_f, J and T_0 all scale with it), a load torque (any torque
#     the shaft delivers is read as friction, inertia or offset), or the chambers' internal leakage (the pressures
#     are measured: a leak changes the flow, which is not logged, not the torque balance).
description: "rotary vane actuator, fleet logger: port displacements 20 cm^3/rad, no torque cell, 40-tooth gear"
motion: rotary
area_rodless: 2.0e-5               # D_A [m^3/rad]: port A pressure turns the shaft towards +angle
area_rod: 2.0e-5                   # D_B [m^3/rad]
measured_forces: {}                # no torque cell
moving_mass: {value: 0.8, identify: true, lower: 0.01, upper: 20.0}   # inertia J [kg m^2]
inclination: 0.0                   # vertical shaft: no gravity torque
gravity: 9.81
offset: {value: 0.0, identify: true, lower: -200.0, upper: 200.0}     # T_0 [N m]
offsets: shared                    # one logger per unit, the gauges zeroed once
mesh_period: 0.15707963267948966   # rad: 2 pi / 40, the angle per tooth of the gear stage
conditioning:
  resample_rate: 1000.0
  td_velocity_speed: 1.0e4         # rad/s^2
  td_acceleration_speed: 1.0e7
  td_filter_factor: 5.0
  compensate_delay: true
  cutoff: 50.0
  order: 4
  filter_forces: true
  dwell_cutoff: 0.0
  dwell_speed: 0.0
  velocity_deadband: 0.0
  max_gap: 0.01                    # the pause between two stroke files is excluded ...
  gap_margin: 0.2                  # ... with the filters' settling after it
matching:
  skip_start: 0.2
  skip_end: 0.2
bounds:                            # N m, N m s/rad, N m/rad
  F_c: [0.5, 500.0]
  F_s: [0.5, 800.0]
  k2: [0.1, 500.0]
  k0: [1.0e2, 1.0e7]
  k1: [0.1, 1.0e4]
  v_str: [1.0e-3, 0.5]             # rad/s
default_model: coulomb_viscous
