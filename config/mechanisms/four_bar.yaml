# Planar four-bar linkage (crank-rocker).  Generated from the geometry stated below; points in m, ground frame.
# Ground pivots A (0, 0), D (0.15, 0); crank |AB| = 0.10, coupler |BC| = 0.20,
# rocker |CD| = 0.12; crank at 1.0 rad; C from the circle intersection.
# Platform: the coupler.
# Expected: n=4 g=4 F=4 L=1, lambda=3 d=3 v=0 zeta=0, M=1 (1R about the
# instantaneous centre: crank and rocker lines meet there), G-K classic -2.
name: four_bar
ground: ground
platform: coupler
joints:
  - {type: R, from: ground, to: crank, point: [0.0, 0.0, 0.0], axis: [0.0, 0.0, 1.0]}
  - {type: R, from: crank, to: coupler, point: [0.05403023058681398, 0.08414709848078966, 0.0], axis: [0.0, 0.0, 1.0]}
  - {type: R, from: coupler, to: rocker, point: [0.25279118103229803, 0.061919085119091694, 0.0], axis: [0.0, 0.0, 1.0]}
  - {type: R, from: rocker, to: ground, point: [0.15, 0.0, 0.0], axis: [0.0, 0.0, 1.0]}
