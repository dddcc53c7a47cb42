# 6-SPS Gough-Stewart platform: the 6-UPS geometry with S joints at the base.  Generated from the geometry stated below; points in m, ground frame.
# Each S-S leg can spin about its own line: six idle freedoms.
# Expected: n=14 g=18 F=42 L=5, lambda=0 d=6, v=0, zeta=6, M=6 (3R3T),
# G-K classic 12.
name: 6-SPS
ground: ground
platform: platform
joints:
  - {type: S, from: ground, to: leg_1_lower, point: [0.29401997335237245, -0.05960079923851836, 0.0]}
  - {type: P, from: leg_1_lower, to: leg_1_upper, point: [0.29401997335237245, -0.05960079923851836, 0.0], axis: [-0.17367832564749747, 0.181202068071593, 0.40137947572742144]}
  - {type: S, from: leg_1_upper, to: platform, point: [0.120341647704875, 0.12160126883307465, 0.40137947572742144]}
  - {type: S, from: ground, to: leg_2_lower, point: [0.29401997335237245, 0.05960079923851836, 0.0]}
  - {type: P, from: leg_2_lower, to: leg_2_upper, point: [0.29401997335237245, 0.05960079923851836, 0.0], axis: [-0.30946532505899704, 0.10748498042464144, 0.41477523256692034]}
  - {type: S, from: leg_2_upper, to: platform, point: [-0.0154453517066246, 0.1670857796631598, 0.41477523256692034]}
  - {type: S, from: ground, to: leg_3_lower, point: [-0.09539418044977306, 0.2844291657624375, 0.0]}
  - {type: P, from: leg_3_lower, to: leg_3_upper, point: [-0.09539418044977306, 0.2844291657624375, 0.0], axis: [-0.03732201581252946, -0.22034927267202514, 0.41374955815863823]}
  - {type: S, from: leg_3_upper, to: platform, point: [-0.13271619626230252, 0.06407989309041233, 0.41374955815863823]}
  - {type: S, from: ground, to: leg_4_lower, point: [-0.19862579290259935, 0.22482836652391908, 0.0]}
  - {type: P, from: leg_4_lower, to: leg_4_upper, point: [-0.19862579290259935, 0.22482836652391908, 0.0], axis: [0.09363765401633431, -0.30114751454303634, 0.39940869606427615]}
  - {type: S, from: leg_4_upper, to: platform, point: [-0.10498813888626504, -0.07631914801911725, 0.39940869606427615]}
  - {type: S, from: ground, to: leg_5_lower, point: [-0.19862579290259952, -0.22482836652391894, 0.0]}
  - {type: P, from: leg_5_lower, to: leg_5_upper, point: [-0.19862579290259952, -0.22482836652391894, 0.0], axis: [0.2410003414600269, 0.09914720460043194, 0.3848709661139404]}
  - {type: S, from: leg_5_upper, to: platform, point: [0.04237454855742739, -0.125681161923487, 0.3848709661139404]}
  - {type: S, from: ground, to: leg_6_lower, point: [-0.0953941804497732, -0.28442916576243743, 0.0]}
  - {type: P, from: leg_6_lower, to: leg_6_upper, point: [-0.0953941804497732, -0.28442916576243743, 0.0], axis: [0.24582767104266284, 0.2536625341183948, 0.3858160713688036]}
  - {type: S, from: leg_6_upper, to: platform, point: [0.15043349059288963, -0.03076663164404265, 0.3858160713688036]}
