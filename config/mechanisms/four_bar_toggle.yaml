# Planar crank-rocker at its extended toggle position: crank and coupler collinear.
# Generated from the geometry stated below; points in m, ground frame.
# Ground pivots A (0, 0), D (0.4, 0); crank |AB| = 0.1, coupler |BC| = 0.35,
# rocker |CD| = 0.2; |AC| = 0.45, so the crank angle is acos((0.45^2 + 0.4^2 - 0.2^2) /
# (2 * 0.45 * 0.4)) = 0.46049 rad, C on the upper circle intersection.
# Platform: the rocker, at the end of its swing: instantaneously still.
# Expected: n=4 g=4 F=4 L=1, lambda=3 d=3 v=0 zeta=0, M=1 (the crank and coupler move),
# platform_dof 0, motion none, platform_still and singular true, G-K classic -2.
name: four_bar_toggle
ground: ground
platform: rocker
joints:
  - {type: R, from: ground, to: crank, point: [0.0, 0.0, 0.0], axis: [0.0, 0.0, 1.0]}
  - {type: R, from: crank, to: coupler, point: [0.08958333333333335, 0.04443901876604487, 0.0], axis: [0.0, 0.0, 1.0]}
  - {type: R, from: coupler, to: rocker, point: [0.403125, 0.1999755844472019, 0.0], axis: [0.0, 0.0, 1.0]}
  - {type: R, from: rocker, to: ground, point: [0.4, 0.0, 0.0], axis: [0.0, 0.0, 1.0]}
