# Sarrus linkage: two RRR limbs of parallel axes, limb 1 along X, limb 2 along Y;
# links 0.12 at 0.8 rad, feet 0.1 from the centre.  Generated from the geometry stated below; points in m, ground frame.
# Expected: n=6 g=6 F=6 L=1, lambda=1 d=5, v=0, zeta=0, M=1 (1T along Z),
# G-K classic 0.
name: sarrus
ground: ground
platform: platform
joints:
  - {type: R, from: ground, to: limb_1_lower, point: [0.0, -0.1, 0.0], axis: [1.0, 0.0, 0.0]}
  - {type: R, from: limb_1_lower, to: limb_1_upper, point: [0.0, -0.18360480512165983, 0.08608273090794273], axis: [1.0, 0.0, 0.0]}
  - {type: R, from: limb_1_upper, to: platform, point: [0.0, -0.1, 0.17216546181588546], axis: [1.0, 0.0, 0.0]}
  - {type: R, from: ground, to: limb_2_lower, point: [0.1, 0.0, 0.0], axis: [0.0, 1.0, 0.0]}
  - {type: R, from: limb_2_lower, to: limb_2_upper, point: [0.18360480512165983, 0.0, 0.08608273090794273], axis: [0.0, 1.0, 0.0]}
  - {type: R, from: limb_2_upper, to: platform, point: [0.1, 0.0, 0.17216546181588546], axis: [0.0, 1.0, 0.0]}
