# NOMINAL calibration of configs/hopejr-left.yaml: not measured on any hand, mirrored from
# configs/hopejr-right.calibration.yaml by `handctl mirror` (each servo whose direction the left hand
# reverses counts the same travel from the other end of the same range).
format: 1
method: nominal
hand: hopejr-left
servos:
  1: {zero_ticks: 662, min_ticks: 212, max_ticks: 812}   # thumb.cmc (inverted)
  2: {zero_ticks: 812, min_ticks: 212, max_ticks: 812}   # thumb.mcp (inverted)
  3: {zero_ticks: 212, min_ticks: 212, max_ticks: 812}   # thumb.pip
  4: {zero_ticks: 812, min_ticks: 212, max_ticks: 812}   # thumb.ip (inverted)
  5: {zero_ticks: 800, min_ticks: 200, max_ticks: 900}   # index radial flexor (direction -1)
  6: {zero_ticks: 224, min_ticks: 124, max_ticks: 824}   # index ulnar flexor
  7: {zero_ticks: 812, min_ticks: 212, max_ticks: 812}   # index pip+dip (inverted)
  8: {zero_ticks: 800, min_ticks: 200, max_ticks: 900}
  9: {zero_ticks: 224, min_ticks: 124, max_ticks: 824}
  10: {zero_ticks: 812, min_ticks: 212, max_ticks: 812}
  11: {zero_ticks: 800, min_ticks: 200, max_ticks: 900}
  12: {zero_ticks: 224, min_ticks: 124, max_ticks: 824}
  13: {zero_ticks: 812, min_ticks: 212, max_ticks: 812}   # ring pip+dip (inverted)
  14: {zero_ticks: 800, min_ticks: 200, max_ticks: 900}
  15: {zero_ticks: 224, min_ticks: 124, max_ticks: 824}
  16: {zero_ticks: 212, min_ticks: 212, max_ticks: 812}   # little pip+dip
