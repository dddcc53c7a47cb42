# Double parallelogram: three equal parallel bars (length 0.2 at 1.1 rad) from
# ground pivots at x = 0, 0.1, 0.2 to a coupler.  Generated from the geometry stated below; points in m, ground frame.
# The third bar repeats a constraint the first two already impose.
# Expected: n=5 g=6 F=6 L=2, lambda=3 d=3, v=1, zeta=0, M=1 (1T: the coupler
# translates on a circle), G-K classic -6, planar G-K 0 without v.
name: double_parallelogram
ground: ground
platform: coupler
joints:
  - {type: R, from: ground, to: bar_1, point: [0.0, 0.0, 0.0], axis: [0.0, 0.0, 1.0]}
  - {type: R, from: bar_1, to: coupler, point: [0.09071922428511547, 0.1782414720122871, 0.0], axis: [0.0, 0.0, 1.0]}
  - {type: R, from: ground, to: bar_2, point: [0.1, 0.0, 0.0], axis: [0.0, 0.0, 1.0]}
  - {type: R, from: bar_2, to: coupler, point: [0.19071922428511548, 0.1782414720122871, 0.0], axis: [0.0, 0.0, 1.0]}
  - {type: R, from: ground, to: bar_3, point: [0.2, 0.0, 0.0], axis: [0.0, 0.0, 1.0]}
  - {type: R, from: bar_3, to: coupler, point: [0.2907192242851155, 0.1782414720122871, 0.0], axis: [0.0, 0.0, 1.0]}
