# Singular configuration, flagged by the singular-value gap.  Generated from the geometry stated below; points in m, ground frame.
# Four-bar with ground 0.10, crank 0.04, coupler 0.09, rocker 0.05: ground + crank
# = coupler + rocker, so all four pivots can line up (a change point, where the
# linkage can switch branches).  Here the crank is 1e-5 rad short of that line.
# Expected: M=1 (n=4 g=4 F=4 L=1, lambda=3 d=3 v=0), but the smallest kept
# singular value is about 3e-6 of the largest: "singular": true.
name: four_bar_near_change_point
ground: ground
platform: coupler
joints:
  - {type: R, from: ground, to: crank, point: [0.0, 0.0, 0.0], axis: [0.0, 0.0, 1.0]}
  - {type: R, from: crank, to: coupler, point: [-0.039999999998, 4.000000000008524e-07, 0.0], axis: [0.0, 0.0, 1.0]}
  - {type: R, from: coupler, to: rocker, point: [0.05000000000198829, 4.459021243647405e-07, 0.0], axis: [0.0, 0.0, 1.0]}
  - {type: R, from: rocker, to: ground, point: [0.1, 0.0, 0.0], axis: [0.0, 0.0, 1.0]}
