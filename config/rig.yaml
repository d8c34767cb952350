# Rig parameters of the shell manipulator (model-reference.md §7), the defaults. SI units throughout.
# The seed's stated values [S] as stated; the guessed ones [G] that move the seed's Sec. 5-6 figures calibrated
# against them within stated bounds (issue 18, studies/seed_calibration.py PARAMETERS; docs/seed-fidelity.md §5):
#   shell-manipulator study seed --calibrate DIR --calibration-budget 10,10 --calibration-members 2
#     --calibration-weight peak_radial_N.right.c0.5=0 --calibration-weight right_permanent_contact_s=0
#     --calibration-start <best of a first run with every figure weighted 1, --calibration-budget 12,12>
# (cost 7.19 -> 1.60 -> 0.0066). Each calibrated line says so and keeps the reconstruction's value beside it;
# the reconstruction as a whole is config/rig_reconstruction.yaml (`--params reconstruction`). The sample bags
# are emulated with this file.
# Figures with the flexible frame (`--set effects.flexible_frame=true`), loaded, c = 0.025 / 0.1 / 0.5 mm:
# peak radial left 3050 / 3522 / 3920 N (seed 3253 / 3650 / 3811), right 1305 / 1657 / 1852 N (seed 1283 /
# 1670 / 4478); axial peaks 218 / 113 N at 0.025 mm (0.07 / 0.09 of the radial; reconstruction 1770 / 2046 N).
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
    inertia_out_of_plane: 2.862731186013223e-6   # [G, calibrated: study seed --calibrate]; one tube 8.63e-7 [C]: the seed's frame is
                                     # "rectangular tubular trusses", laterally stiffer than one tube (bound 10x)
    height: 0.100
    width: 0.060
    torsion_constant: 1.82e-6        # Bredt: 4 A_m^2 t / s_m, A_m = 0.095 x 0.055, t = 5 mm [C]
  hub_half_span: 0.43374696390887135   # b [G, calibrated: study seed --calibrate] (was 0.40); beam 3 spans 2b
  arm_root_x: 0.05                   # beams 1, 2 start at the hub rim [G]
  arm_length: 0.85                   # beams 1, 2 [G]; beam 3 therefore at x = 0.90 m
  tail_beam_length: 0.30             # beam 4 [G]
  hub_mass: 17.263180705129027       # each [G, calibrated: study seed --calibrate] (was 15)
  hub_inertia: 0.06                  # each [G]
  ramming_mass:
    mass: 160.0                      # [G, calibrated: study seed --calibrate] (was 120; at the upper bound of 60-160)
    inertia: 3.0                     # [G]
    position: [0.5359477290619834, 0.10]   # x [G, calibrated: study seed --calibrate] (was 0.62), y [G]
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
  contact_length: 0.028268890264612302   # L [G, calibrated: study seed --calibrate] (was 0.040)
  closing_ring_radius: 0.035         # r_0b [G]
  annulus_inner_radius: 0.025        # [G]
  youngs_modulus: 206.0e9
  poisson_ratio: 0.3
  restitution: 0.9                   # [L-typical]
  contact_law: conformal             # conformal | elastic_foundation | pereira | lankarani_nikravesh
  damping_law: flores                # flores | lankarani_nikravesh | hu_guo | gonthier
  impact_velocity_floor: 1.0e-3      # [G]
  axial_stiffness: 166841338.10031608   # K_a [G, calibrated: study seed --calibrate]; the rigid flat-punch annulus 5e9 is the upper bound, a
                                     # closing ring bending as a plate or a thrust washer is 1-2 decades softer
  axial_damping_law: hu_guo
  friction_coefficient: 0.1          # [L-typical]
  friction_v0: 1.0e-4
  friction_v1: 1.0e-3
  # Flexible frame: how a bearing holds its hub's tilt about X, Y: free (seed, "misalignment neglected") |
  # compliant | locked. compliant (with free play) because a 40 mm bearing at c = 25 um lets the journal tilt
  # only 2c/L = 1.25e-3 rad (40 mm reconstruction; 1.77e-3 at the calibrated 28 mm), while free hubs sag
  # 5.4e-3 rad under gravity alone (the journal would cut 84 um into the bore), and locked makes 40 mm bearings
  # carry ~440 N m. It is also the only model whose load split follows the paper's trend (reconstruction): the
  # right joint's share and peak rise with clearance (1058/1234/1676 N at 0.025/0.1/0.5 mm; free
  # 1401/1432/1678, locked 966/879/679; paper 1283/1670/4478).
  tilt_model: compliant
  tilt_stiffness: 65135.81450265335  # [G, calibrated: study seed --calibrate]; was K_n L^2 / 12 = 2e5 of the line contact (K_n = 1.5e9 N/m
                                     # at 1 kN, c = 25 um, L = 40 mm) [C], bounds 2e4-2e6
  tilt_free_play: true               # moment only beyond a tilt of 2 c / L (1.77e-3 rad at c = 25 um) [G]

hydraulics:
  bore_diameter: 0.050               # [G]
  rod_diameter: 0.028
  stroke: 0.320                      # [G] (reference: 300 mm; the 55° swing uses 0.3075 m)
  rod_attachment: [0.33525725706463755, 0.09]   # point B on beam 1, frame-local: x [G, calibrated: study seed --calibrate] (was 0.34), y [G]
  support_position: [-0.22, -0.74]   # point A, global [G]
  support_axial_offset: 0.009907053187219919   # A further out in Z than B: small axial joint load [G, calibrated: study seed --calibrate]
                                     # (was 0.005; at the upper bound of 0-0.01, weakly determined)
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
