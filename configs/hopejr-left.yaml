# HopeJr left hand (LeRobot's hope_jr robot, HopeJrHand with side "left") on 16 Feetech SCS0009 servos:
# configs/hopejr-right.yaml mirrored by `handctl mirror` (docs/hands.md), with LeRobot's own left build.
#
# Sources (facts; no LeRobot file copied): huggingface/lerobot at commit 7427f318 (2026-08-23),
# src/lerobot/robots/hope_jr/hope_jr_hand.py l.46-58 (LEFT_HAND_INVERSIONS: thumb_cmc, thumb_mcp,
# thumb_dip, index/middle/ring/pinky_radial_flexor, index/middle/ring_pip_dip; pinky_pip_dip commented
# out) and l.97 (the left hand uses that list), the rest as configs/hopejr-right.yaml says.
#
# Servo directions: exactly LeRobot's left inversions (direction -1 / inverted: true, LeRobot's
# drive_mode 1), not the right hand's flipped, which would differ on servos 2, 3, 4 and 13.
# `servos.other_side` lists the right hand's (RIGHT_HAND_INVERSIONS), so mirroring back gives
# configs/hopejr-right.yaml. NOMINAL like the right hand: every range, arm and the calibration file.
# Abduction: positive = toward the little finger, on both hands (docs/hands.md).

name: hopejr-left
description: HopeJr left hand (LeRobot hope_jr), 16 SCS0009 tendon servos; ranges nominal
side: left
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
  # are LeRobot's drive_mode 1 servos of the left hand.
  defaults: {model: SCS0009, pulley_radius_mm: 6.0, ticks_per_rev: 1229, spool_radius_mm: 6.0}
  other_side: {reversed: [2, 4, 6, 9, 12, 13, 15, 16]}   # LeRobot's RIGHT_HAND_INVERSIONS, by id
  list:
    - {id: 1, channel: thumb.cmc, transmission: linear, inverted: true, lerobot: thumb_cmc}
    - {id: 2, channel: thumb.mcp, transmission: linear, inverted: true, lerobot: thumb_mcp}
    - {id: 3, channel: thumb.pip, transmission: linear, lerobot: thumb_pip}
    - {id: 4, channel: thumb.ip, transmission: linear, inverted: true, lerobot: thumb_dip}
    - {id: 5, channel: index.mcp, routing: {index.abd: -4.0, index.mcp: 8.0}, direction: -1, lerobot: index_radial_flexor}
    - {id: 6, channel: index.abd, routing: {index.abd: 4.0, index.mcp: 8.0}, lerobot: index_ulnar_flexor}
    - {id: 7, channel: index.pip, transmission: coupled, joints: {index.pip: 1, index.dip: "2/3"}, inverted: true, lerobot: index_pip_dip}
    - {id: 8, channel: middle.mcp, routing: {middle.abd: -4.0, middle.mcp: 8.0}, direction: -1, lerobot: middle_radial_flexor}
    - {id: 9, channel: middle.abd, routing: {middle.abd: 4.0, middle.mcp: 8.0}, lerobot: middle_ulnar_flexor}
    - {id: 10, channel: middle.pip, transmission: coupled, joints: {middle.pip: 1, middle.dip: "2/3"}, inverted: true, lerobot: middle_pip_dip}
    - {id: 11, channel: ring.mcp, routing: {ring.abd: -4.0, ring.mcp: 8.0}, direction: -1, lerobot: ring_radial_flexor}
    - {id: 12, channel: ring.abd, routing: {ring.abd: 4.0, ring.mcp: 8.0}, lerobot: ring_ulnar_flexor}
    - {id: 13, channel: ring.pip, transmission: coupled, joints: {ring.pip: 1, ring.dip: "2/3"}, inverted: true, lerobot: ring_pip_dip}
    - {id: 14, channel: little.mcp, routing: {little.abd: -4.0, little.mcp: 8.0}, direction: -1, lerobot: pinky_radial_flexor}
    - {id: 15, channel: little.abd, routing: {little.abd: 4.0, little.mcp: 8.0}, lerobot: pinky_ulnar_flexor}
    - {id: 16, channel: little.pip, transmission: coupled, joints: {little.pip: 1, little.dip: "2/3"}, lerobot: pinky_pip_dip}
bus:
  protocol: feetech
  baud: 1000000
  rate_hz: 100
  feedback_every: 1
calibration: hopejr-left.calibration.yaml
