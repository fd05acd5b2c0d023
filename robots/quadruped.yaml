# Quadruped, ~40 cm, 450 g: 2 independent leg pairs (XL-320 lift + shoulder per leg), one AX-12A body joint
# Angles in degrees in the joint frame (method.md signs); servo ticks =
# 512 + (zero_offset_deg + direction * angle) / (300/1024). Lengths in metres, mass in kg.
name: quadruped
description: "Quadruped, ~40 cm, 450 g: 2 independent leg pairs (XL-320 lift + shoulder per leg), one AX-12A body joint"
bus:
  baud_rate: 1000000
joints:
  - {name: L1.lift, id: 1, model: XL-320, zero_offset_deg: 0.0, direction: 1, limits_deg: [-20, 60]}
  - {name: L1.shoulder, id: 2, model: XL-320, zero_offset_deg: 0.0, direction: 1, limits_deg: [-60, 60]}
  - {name: R1.lift, id: 3, model: XL-320, zero_offset_deg: 0.0, direction: -1, limits_deg: [-20, 60]}
  - {name: R1.shoulder, id: 4, model: XL-320, zero_offset_deg: 0.0, direction: -1, limits_deg: [-60, 60]}
  - {name: L2.lift, id: 5, model: XL-320, zero_offset_deg: 0.0, direction: 1, limits_deg: [-20, 60]}
  - {name: L2.shoulder, id: 6, model: XL-320, zero_offset_deg: 0.0, direction: 1, limits_deg: [-60, 60]}
  - {name: R2.lift, id: 7, model: XL-320, zero_offset_deg: 0.0, direction: -1, limits_deg: [-20, 60]}
  - {name: R2.shoulder, id: 8, model: XL-320, zero_offset_deg: 0.0, direction: -1, limits_deg: [-60, 60]}
  - {name: body1, id: 10, model: AX-12A, zero_offset_deg: 0.0, direction: 1, limits_deg: [-60, 60]}
geometry:
  body_length_m: 0.40
  mass_kg: 0.45
  segment_length_m: 0.20      # fore pair to hind pair, one body joint midway
  hip_half_width_m: 0.06      # spine to hip
  leg_length_m: 0.09          # hip to foot, projected on the ground
  com_offset_m: 0.0
ground:
  model: granular_rft         # poppy seeds (Li, Zhang & Goldman 2013 coefficient form)
  params:
    zeta_n_per_m3: 2.0e5      # material scale of the RFT stress coefficients
    foot_area_m2: 4.0e-4      # 2 cm x 2 cm foot
    depth_m: 0.01             # intrusion depth of a stance foot
    slip_speed_m_s: 1.0e-3    # regularisation of the rate-independent force direction
gait:
  amp_shoulder_deg: 30        # A_theta (eq. 3)
  amp_body_deg: 30            # A_alpha (eq. 4)
  lift_stance_deg: 0          # lift joint angle while the foot is down
  lift_swing_deg: 35          # lift joint angle while the foot is up
  freq_hz: 0.5
  body_mode: rule
  lift_smoothing: 0.2         # each raised-cosine ramp takes 20 % of the swing
  D: 0.75
  phi: 0.25
tracking:
  rigid_body: quadruped
  forward_axis: "+Z"
  up_axis: "+Y"
