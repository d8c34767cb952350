# Rig parameters of the shell manipulator: the reconstruction of model-reference.md §7, as it stood before the
# seed calibration (issue 26). NOT the defaults (config/rig.yaml): the guessed [G] geometry, masses, tilt and
# axial stiffness as reconstructed, not calibrated against the seed's Sec. 5-6 figures (`--params reconstruction`;
# docs/seed-fidelity.md §2-3 were measured on it). The sample bags are emulated with the defaults, not with this
# file. SI units throughout.
# Tags from the reference: [S] stated in the seed paper, [L] literature, [G] engineering guess, [C] calculated.
# Global frame: X horizontal, Y up (gravity -Y), Z along the hub axis. Frame-local: x along the arm from the
# hub axis, y in-plane normal. Left hub (H1, cylinder side) at z = +b, right hub (H2) at z = -b.

environment:
  gravity: 9.81

structure:
  material: {youngs_modulus: 206.0e9, shear_modulus: 79.2e9, density: 7850.0, poisson_ratio: 0.3}   # [L]
  shear_factor: 0.6                  # rectangular hollow section, strong axis [L/G]
  section:                           # tube 100 x 60 x 5 [G], properties [C]
    area: 1.5e-3
    inertia_in_plane: 1.963e-6
    inertia_out_of_plane: 8.63e-7
    height: 0.100
    width: 0.060
    torsion_constant: 1.82e-6        # Bredt: 4 A_m^2 t / s_m, A_m = 0.095 x 0.055, t = 5 mm [C]
  hub_half_span: 0.40                # b [G]; beam 3 spans 2b = 0.80 m
  arm_root_x: 0.05                   # beams 1, 2 start at the hub rim [G]
  arm_length: 0.85                   # beams 1, 2 [G]; beam 3 therefore at x = 0.90 m
  tail_beam_length: 0.30             # beam 4 [G]
  hub_mass: 15.0                     # each [G]
  hub_inertia: 0.06                  # each [G]
  ramming_mass: {mass: 120.0, inertia: 3.0, position: [0.62, 0.10]}   # [G]
  shell: {mass: 45.0, inertia: 0.14, position: [0.65, 0.18]}          # 155 mm class round [G]
  modal_damping_ratio: 0.015         # [G]
  modes_per_beam: 2                  # [G]
  out_of_plane_modes: 2              # beam 3 [G]
  elements_per_beam: 20
  strain_gauge: {position_fraction: 0.5, distance: 0.050}   # centre of the lower side of beams 1, 2 [S/G]

joints:
  journal_radius: 0.025              # Ø50 H7/f7 [G]
  radial_clearance: 2.5e-5           # median of the fit tolerance [S]
  axial_clearance: 1.0e-4            # [S]
  contact_length: 0.040              # L [G]
  closing_ring_radius: 0.035         # r_0b [G]
  annulus_inner_radius: 0.025        # [G]
  youngs_modulus: 206.0e9
  poisson_ratio: 0.3
  restitution: 0.9                   # [L-typical]
  contact_law: conformal             # conformal | elastic_foundation | pereira | lankarani_nikravesh
  damping_law: flores                # flores | lankarani_nikravesh | hu_guo | gonthier
  impact_velocity_floor: 1.0e-3      # [G]
  axial_stiffness: 5.0e9             # K_a, flat-punch equivalent of the annulus [G]
  axial_damping_law: hu_guo
  friction_coefficient: 0.1          # [L-typical]
  friction_v0: 1.0e-4
  friction_v1: 1.0e-3
  # Flexible frame: how a bearing holds its hub's tilt about X, Y: free (seed, "misalignment neglected") |
  # compliant | locked. compliant (with free play) because a 40 mm bearing at c = 25 um lets the journal tilt
  # only 2c/L = 1.25e-3 rad, while free hubs sag 5.4e-3 rad under gravity alone (the journal would cut 84 um
  # into the bore), and locked makes 40 mm bearings carry ~440 N m. It is also the only model whose load split
  # follows the paper's trend: the right joint's share and peak rise with clearance (1058/1234/1676 N at
  # 0.025/0.1/0.5 mm; free 1401/1432/1678, locked 966/879/679; paper 1283/1670/4478); free is closer to the
  # paper's absolute peaks at 0.025 mm (left 3266 vs compliant 2782, paper 3253 N).
  tilt_model: compliant
  tilt_stiffness: 2.0e5              # K_n L^2 / 12 of the line contact, K_n = 1.5e9 N/m at 1 kN, c = 25 um [C]
  tilt_free_play: true               # moment only beyond a tilt of 2 c / L (1.25e-3 rad at c = 25 um) [G]

hydraulics:
  bore_diameter: 0.050               # [G]
  rod_diameter: 0.028
  stroke: 0.320                      # [G] (reference: 300 mm; the 55° swing uses 0.3075 m)
  rod_attachment: [0.34, 0.09]       # point B on beam 1, frame-local [G]
  support_position: [-0.22, -0.74]   # point A, global [G]
  support_axial_offset: 0.005       # A sits 5 mm further out in Z than B: small axial joint load [G]
  support_stiffness: [6.4e7, 6.4e7, 6.4e7]   # Kx, Ky, Kz; "6.4x10^? N/m" in the seed [G]
  support_mass: 4.0                  # [G]
  support_damping_ratio: 0.05        # [G]
  supply_pressure: 12.0e6            # [G]
  tank_pressure: 0.3e6               # [G]
  bulk_modulus: 7.0e8                # effective [L-typical]
  oil_density: 870.0                 # [L]
  dead_volume_rodless: 5.0e-5        # [G]
  dead_volume_rod: 5.0e-5            # [G]
  leakage_coefficient: 1.0e-13       # [G]
  barrel_mass: 8.0                   # [G]
  rod_mass: 4.0                      # [G]
  min_pressure: 5.0e4                # cavitation floor
  valve:
    rated_flow: 1.0e-3               # 60 L/min [G]
    rated_pressure_drop: 3.5e6       # total [G]
    natural_frequency: 251.327       # 2 pi 40 Hz [G]
    damping_ratio: 0.7
    laminar_pressure: 1.0e5
    dead_band: 0.0

# Starting set of model-reference §5.2 [C] with two changes (issue 18) so the film shows the two signatures the
# modified LuGre model exists for, both tested in test_friction.py:
# * film_form B (A in §5.2): in form A the film scales only (1 - h) F_s S(v), and S(v) = exp(-(v/v_str)^2) is
#   ~1e-17 at v_b, so the film did nothing above ~20 mm/s: the steady minimum sat at 15.4 mm/s, not at v_b, and
#   the lag of the fluid friction (T_c) made the decelerating branch lie 0.6 / 2.4 / 9.4 N *above* the
#   accelerating one at 30 mm/s (5-55 mm/s sinusoids at 0.5 / 2 / 8 rad/s). Form B: -> +7.6 / +18.8 / +25.4 N.
# * K_f 3.0 (2.5): the steady minimum falls at v_b only if the film's slope beats the viscous one there,
#   (2/3) K_f v_b^(-1/3) F_c > k2: 1411 > 1200 N s/m (2.5 gave 1176: minimum at 47 mm/s); K_f v_b^(2/3) = 0.41.
# T_c stays: above v_b (film saturated) its lag is the Tran-type fluid-friction hysteresis, decelerating higher.
friction:
  model: lugre_film                  # lugre_film | lugre | stribeck | coulomb_viscous
  film_form: B                       # A | B (§5.1)
  zeta_reading: stribeck_exponent    # stribeck_exponent | film_exponent
  k0: 2.0e6
  k1: 1.5e3
  k2: 1.2e3
  K_f: 3.0
  T_c: 0.02
  F_s: 420.0
  F_c: 260.0
  v_str: 0.008
  v_b: 0.05
  zeta: 2.0
  tau_hp: 0.02
  tau_hn: 0.4
  tau_h0: 8.0
  dwell_velocity: 1.0e-4
  pressure_coefficient: 0.0
  reference_pressure_sum: 5.0e6

motion:
  initial_angle: -3.141592653589793  # -180 deg [S]
  settle_time: 0.2                   # [S]
  swing_angle: 0.9599310885968813    # 55 deg elevation [G]
  swing_duration: 1.2                # 5th-order rest-to-rest [G]
  duration: 2.0
  drive_mode: valve                  # valve | pressure
  controller:
    position_gain: 2.0
    velocity_gain: 0.0 
    integral_gain: 0.0
    velocity_feedforward: 1.0

solver:
  method: auto                       # rkf45 (rigid frame), rkf45_extrapolated (flexible: 14.3k steps not 20.9k)
  rtol: 1.0e-6
  atol_position: 1.0e-9
  atol_velocity: 1.0e-7
  atol_pressure: 10.0
  atol_other: 1.0e-6
  atol_modal_velocity: 1.0e-6       # flexible frame: 10x atol_velocity (issue 4 speed; studies within 0.04 %)
  initial_step: 1.0e-6
  max_step: 1.0e-4                   # rigid frame
  flexible_max_step: 2.0e-4          # flexible frame; keeps the modes up to 1.25 kHz (period >= 4 steps)
  min_step: 1.0e-12
  output_rate: 1000.0
  penetration_limit: 1.0e-3
  reproducible: false                # true: bitwise-equal runs on any x86-64 (needs OPENBLAS_CORETYPE=Prescott; README)

effects:
  gravity: true
  radial_contact: true
  axial_contact: true
  joint_friction: true
  cylinder_friction: true
  film_dynamics: true
  pressure_factor: false
  flexible_frame: false
  dynamic_stiffening: true
  support_compliance: true
  cylinder_inertia: true
  varying_oil_mass: true
  valve_dynamics: true
  shell_load: true

extensions: {}

# the friction section belongs to the shell cylinder's force balance (config/identification/shell_cylinder.yaml):
# refine on a session of other rig terms calibrates it to the data first; identify-friction --out writes this
# section with the rig terms and the force-balance terms it identified
force_balance:
  rig_terms: shell_cylinder
