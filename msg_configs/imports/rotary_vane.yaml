# Column map for the fleet logger of industrial rotary vane actuators (rig/fleet.py rotary_vane_logs writes logs
# in its format): one tab-separated file per stroke, a header whose names carry units ("P_A [cnt]": the map
# writes P_A_cnt), the sample index as time at 1 kHz, raw counts of a 16-bit absolute encoder and of three
# 0-400 bar gauges (ports A, B and the supply), three accelerations, three temperatures, a valve command, a
# status word, and five text columns at the end that the logger fills only on the first rows. No torque cell.
# The encoder's counts per revolution are stated; the gauges' scale is not (nobody has their calibration
# sheets): the nominal 400 bar full scale is a guess, so pressures, and every torque, friction and inertia
# derived from them, are in relative units (the gauges' scale x the displacement).
# Import a unit's strokes into one bag:
#     shell-manipulator import LOG_FOLDER --map rotary_vane --out unit_bag
# then identify / diagnose with the rig terms config/identification/rotary_vane.yaml.
description: "rotary vane actuator fleet logger: shaft angle, port pressures (raw counts, gauge scale unknown)"
format: table
separator: tab
header: true
time: {column: Sample, unit: sample, rate: 1000.0}
constants:
  rad_per_count: 9.587379924285257e-05      # 2 pi / 65536 (stated: the encoder's resolution)
  bar_per_count: 6.103608758678569e-03      # 400 bar / 65535 (a guess: the gauges' nominal range)
signals:
  actuator_angle: {expression: "rad_per_count * Angle_cnt", unit: rad}
  pressure_rodless: {expression: "bar_per_count * P_A_cnt", unit: bar, scale: unknown}
  pressure_rod: {expression: "bar_per_count * P_B_cnt", unit: bar, scale: unknown}
