"""The measurement layer: what the rig's sensors make of the physical quantities, and back.

`transforms`: the sensor-side extensions (delay, scale, offset of a channel) applied to model outputs
(`to_measured`) and undone on measured inputs (`to_true`); `replay`: the one time-origin rule by which a
recording's measured pressures drive the model. Below refine/, the studies and the nodes, above model/.
"""
