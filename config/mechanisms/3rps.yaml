# 3-RPS parallel manipulator.  Generated from the geometry stated below; points in m, ground frame.
# Base radius 0.2, platform radius 0.1, R axes tangent to the base circle;
# platform at height 0.25 with roll 0.2 rad, pitch -0.15 rad, its parasitic x, y,
# yaw solved so each S centre lies in its R joint's plane (residual 6.9e-18).
# Expected: n=8 g=9 F=15 L=2, lambda=0 d=6, v=0, zeta=0, M=3 (2R1T), G-K classic 3.
name: 3-RPS
ground: ground
platform: platform
joints:
  - {type: R, from: ground, to: leg_1_lower, point: [1.2246467991473533e-17, 0.2, 0.0], axis: [-1.0, 6.123233995736766e-17, 0.0]}
  - {type: P, from: leg_1_lower, to: leg_1_upper, point: [1.2246467991473533e-17, 0.2, 0.0], axis: [-6.174935825554708e-18, -0.1023725131065924, 0.2696438488363065]}
  - {type: S, from: leg_1_upper, to: platform, point: [6.071532165918825e-18, 0.09762748689340761, 0.2696438488363065]}
  - {type: R, from: ground, to: leg_2_lower, point: [-0.17320508075688779, -0.09999999999999995, 0.0], axis: [0.4999999999999997, -0.8660254037844388, 0.0]}
  - {type: P, from: leg_2_lower, to: leg_2_upper, point: [-0.17320508075688779, -0.09999999999999995, 0.0], axis: [0.08982097561881972, 0.05185816445240034, 0.22723635368022263]}
  - {type: S, from: leg_2_upper, to: platform, point: [-0.08338410513806807, -0.04814183554759961, 0.22723635368022263]}
  - {type: R, from: ground, to: leg_3_lower, point: [0.17320508075688767, -0.10000000000000009, 0.0], axis: [0.5000000000000004, 0.8660254037844384, 0.0]}
  - {type: P, from: leg_3_lower, to: leg_3_upper, point: [0.17320508075688767, -0.10000000000000009, 0.0], axis: [-0.08534847929815587, 0.04927596749771555, 0.25311979748347085]}
  - {type: S, from: leg_3_upper, to: platform, point: [0.08785660145873181, -0.050724032502284536, 0.25311979748347085]}
