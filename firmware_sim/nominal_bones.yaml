# Nominal bone lengths for hands whose config gives no finger geometry (ORCA v2, HopeJr: linear
# joints, no length_mm). Estimates of an adult hand, not measured on either robot; only the MJCF's
# bodies, drawing and contact geometry use them (the statics come from the servos, not the bones).
# length_mm: the finger's phalanges (and, for a thumb with a cmc, its metacarpal) end to end.
# ratios: how length_mm splits over the finger's flexion joints, by how many it has.
fingers:
  thumb: {length_mm: 95}
  index: {length_mm: 80}
  middle: {length_mm: 88}
  ring: {length_mm: 82}
  little: {length_mm: 66}
default_length_mm: 75
ratios:
  1: [1]
  2: [3, 2]
  3: [5, 3, 2]
  4: [6, 5, 3, 2]
