# Singular configuration: the four-bar of four_bar_near_change_point.yaml with
# all four pivots on one line (A 0, B -0.04, C 0.05, D 0.1 on the X axis).  Generated from the geometry stated below; points in m, ground frame.
# Expected: the twists span only 2 dimensions, so the first-order count is instantaneous:
# lambda=4 d=2 v=0, dof 2, while the linkage has one finite DoF on either branch.
# The second-order closure test fails: "singular": true.
name: four_bar_change_point
ground: ground
platform: coupler
joints:
  - {type: R, from: ground, to: crank, point: [0.0, 0.0, 0.0], axis: [0.0, 0.0, 1.0]}
  - {type: R, from: crank, to: coupler, point: [-0.04, 4.898587196589413e-18, 0.0], axis: [0.0, 0.0, 1.0]}
  - {type: R, from: coupler, to: rocker, point: [0.049999999999999996, 1.749495427353362e-18, 0.0], axis: [0.0, 0.0, 1.0]}
  - {type: R, from: rocker, to: ground, point: [0.1, 0.0, 0.0], axis: [0.0, 0.0, 1.0]}
