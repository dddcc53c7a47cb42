# Bennett linkage (spatial 4R).  Generated from the geometry stated below; points in m, ground frame.
# Links a = 0.1, b = a sin(60 deg)/sin(30 deg) = 0.17320508, twist angles 30 and
# 60 deg (opposite links equal, a/sin(alpha) = b/sin(beta)); Denavit-Hartenberg
# loop prod Rz(theta_i) Tx(a_i) Rx(alpha_i) = I with theta_1 = 1.2 rad, the other
# joint angles by Newton's method (closure residual 9.4e-16).
# Platform: the coupler (link opposite the ground).
# Expected: n=4 g=4 F=4 L=1, the four axes span a 3-system: lambda=3 d=3, v=0,
# M=1 (a screw motion, 1H), G-K classic -2.
name: bennett
ground: ground
platform: coupler
joints:
  - {type: R, from: ground, to: link_1, point: [0.036235775447667366, 0.09320390859672263, 0.0], axis: [0.4660195429836131, -0.18117887723833678, 0.8660254037844387]}
  - {type: R, from: link_1, to: coupler, point: [-0.08500625648065299, -0.023563570380408502, 0.04081330110659264], axis: [-0.2356357038040849, 0.5295029393094132, 0.8149248139279142]}
  - {type: R, from: coupler, to: link_3, point: [-0.17320508075688776, 5.551115123125783e-17, -6.938893903907228e-18], axis: [3.41386979208522e-16, 0.8660254037844386, 0.5000000000000001]}
  - {type: R, from: link_3, to: ground, point: [0.0, 0.0, 0.0], axis: [0.0, 0.0, 1.0]}
