# HopeJr right hand (LeRobot's hope_jr robot, HopeJrHand) on 16 Feetech SCS0009 servos.
#
# Sources (facts; no LeRobot file copied): huggingface/lerobot at commit 7427f318 (2026-08-23),
# src/lerobot/robots/hope_jr/hope_jr_hand.py l.68-95 (servo ids and names, all "scs0009", protocol 1)
# and l.35-44 (the right hand's inverted servos: drive_mode 1), docs/source/hope_jr.mdx l.41-57 (what
# each servo does: the radial flexor moves the finger's base toward the thumb, the ulnar flexor toward
# the little finger, together they flex the mcp; one servo flexes pip and dip together),
# src/lerobot/motors/feetech/tables.py (SCS0009: 1024 positions, model number 1284, big-endian words).
#
# NOMINAL (LeRobot ships no joint angles or ranges: each hand's servo ranges are set in its GUI):
# every joint range, speed, moment arm, pulley and spool radius below, the pip:dip distribution 2/3
# (paper eq. (2)), and the whole calibration file. Calibrate a real hand before trusting positions.
# Servo names: thumb_cmc 1, thumb_mcp 2, thumb_pip 3, thumb_dip 4 (thumb.ip here, the thumb's distal
# joint, as `handctl import orca` names ORCA's thumb_dip); <finger>_radial_flexor,
# <finger>_ulnar_flexor, <finger>_pip_dip for index 5-7, middle 8-10, ring 11-13, pinky (little) 14-16.
# `lerobot:` on each servo is LeRobot's motor name (an alias of the id: `pose --units lerobot`,
# `import/export lerobot`). The left hand (configs/hopejr-left.yaml, `handctl mirror`): LeRobot builds
# it with its own inversions, LEFT_HAND_INVERSIONS (hope_jr_hand.py l.46-58: thumb_cmc, thumb_mcp,
# thumb_dip, the radial flexors and the index, middle and ring pip_dip; pinky_pip_dip commented out),
# which are not this hand's flipped (they differ on servos 2, 3, 4 and 13): `servos.other_side` below.
# Abduction: positive = toward the little finger (docs/hands.md).

name: hopejr-right
description: HopeJr right hand (LeRobot hope_jr), 16 SCS0009 tendon servos; ranges nominal
side: right
fingers:
  thumb:
    joints:
      cmc: {kind: linear, min_deg: -20, max_deg: 60, max_speed_dps: 200}   # nominal
      mcp: {kind: linear, min_deg: 0, max_deg: 90, max_speed_dps: 200}     # nominal
      pip: {kind: linear, min_deg: 0, max_deg: 90, max_speed_dps: 200}     # nominal
      ip: {kind: linear, min_deg: 0, max_deg: 90, max_speed_dps: 200}      # nominal; LeRobot's thumb_dip
  index:
    joints:
      abd: {kind: linear, min_deg: -20, max_deg: 20, max_speed_dps: 200}   # nominal
      mcp: {kind: linear, min_deg: 0, max_deg: 90, max_speed_dps: 200}     # nominal
      pip: {kind: linear, min_deg: 0, max_deg: 100, max_speed_dps: 200}    # nominal
      dip: {kind: linear, min_deg: 0, max_deg: 70, max_speed_dps: 200}     # nominal; one servo with the pip
  middle:
    joints:
      abd: {kind: linear, min_deg: -20, max_deg: 20, max_speed_dps: 200}
      mcp: {kind: linear, min_deg: 0, max_deg: 90, max_speed_dps: 200}
      pip: {kind: linear, min_deg: 0, max_deg: 100, max_speed_dps: 200}
      dip: {kind: linear, min_deg: 0, max_deg: 70, max_speed_dps: 200}
  ring:
    joints:
      abd: {kind: linear, min_deg: -20, max_deg: 20, max_speed_dps: 200}
      mcp: {kind: linear, min_deg: 0, max_deg: 90, max_speed_dps: 200}
      pip: {kind: linear, min_deg: 0, max_deg: 100, max_speed_dps: 200}
      dip: {kind: linear, min_deg: 0, max_deg: 70, max_speed_dps: 200}
  little:
    joints:
      abd: {kind: linear, min_deg: -20, max_deg: 20, max_speed_dps: 200}
      mcp: {kind: linear, min_deg: 0, max_deg: 90, max_speed_dps: 200}
      pip: {kind: linear, min_deg: 0, max_deg: 100, max_speed_dps: 200}
      dip: {kind: linear, min_deg: 0, max_deg: 70, max_speed_dps: 200}
couplings:
  list:
    # neighbouring fingers do not cross: a finger stays at most 5° toward the thumb of the one on its thumb side
    # ... (nominal; positive abduction is toward the little finger)
    - {joint: middle.abd, by: index.abd, lo: [[-20, -25], [20, 15]]}
    - {joint: ring.abd, by: middle.abd, lo: [[-20, -25], [20, 15]]}
    - {joint: little.abd, by: ring.abd, lo: [[-20, -25], [20, 15]]}
servos:
  # the thumb: one servo per joint, 1:1 (nominal: its travel over the joint's range). The flexor pair of
  # each finger: two tendons over the mcp (8 mm/rad, nominal) that also cross the abduction (4 mm/rad,
  # nominal), the radial one shortening toward the thumb, the ulnar one toward the little finger; the
  # pip_dip servo drives pip and dip together (dip = 2/3 pip, nominal). direction -1 / inverted: true
  # are LeRobot's drive_mode 1 servos of the right hand.
  defaults: {model: SCS0009, pulley_radius_mm: 6.0, ticks_per_rev: 1229, spool_radius_mm: 6.0}
  other_side: {reversed: [1, 2, 4, 5, 7, 8, 10, 11, 13, 14]}   # LeRobot's LEFT_HAND_INVERSIONS, by id
  list:
    - {id: 1, channel: thumb.cmc, transmission: linear, lerobot: thumb_cmc}
    - {id: 2, channel: thumb.mcp, transmission: linear, inverted: true, lerobot: thumb_mcp}
    - {id: 3, channel: thumb.pip, transmission: linear, lerobot: thumb_pip}
    - {id: 4, channel: thumb.ip, transmission: linear, inverted: true, lerobot: thumb_dip}
    - {id: 5, channel: index.mcp, routing: {index.abd: -4.0, index.mcp: 8.0}, lerobot: index_radial_flexor}
    - {id: 6, channel: index.abd, routing: {index.abd: 4.0, index.mcp: 8.0}, direction: -1, lerobot: index_ulnar_flexor}
    - {id: 7, channel: index.pip, transmission: coupled, joints: {index.pip: 1, index.dip: "2/3"}, lerobot: index_pip_dip}
    - {id: 8, channel: middle.mcp, routing: {middle.abd: -4.0, middle.mcp: 8.0}, lerobot: middle_radial_flexor}
    - {id: 9, channel: middle.abd, routing: {middle.abd: 4.0, middle.mcp: 8.0}, direction: -1, lerobot: middle_ulnar_flexor}
    - {id: 10, channel: middle.pip, transmission: coupled, joints: {middle.pip: 1, middle.dip: "2/3"}, lerobot: middle_pip_dip}
    - {id: 11, channel: ring.mcp, routing: {ring.abd: -4.0, ring.mcp: 8.0}, lerobot: ring_radial_flexor}
    - {id: 12, channel: ring.abd, routing: {ring.abd: 4.0, ring.mcp: 8.0}, direction: -1, lerobot: ring_ulnar_flexor}
    - {id: 13, channel: ring.pip, transmission: coupled, joints: {ring.pip: 1, ring.dip: "2/3"}, inverted: true, lerobot: ring_pip_dip}
    - {id: 14, channel: little.mcp, routing: {little.abd: -4.0, little.mcp: 8.0}, lerobot: pinky_radial_flexor}
    - {id: 15, channel: little.abd, routing: {little.abd: 4.0, little.mcp: 8.0}, direction: -1, lerobot: pinky_ulnar_flexor}
    - {id: 16, channel: little.pip, transmission: coupled, joints: {little.pip: 1, little.dip: "2/3"}, inverted: true, lerobot: pinky_pip_dip}
bus:
  protocol: feetech
  baud: 1000000
  rate_hz: 100
  feedback_every: 1
calibration: hopejr-right.calibration.yaml
