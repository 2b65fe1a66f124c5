# A gallery of piecewise Bezier curves, each drawn as a tube beside its control polygon
# (thin grey tubes, small grey spheres at the control points).  The large spheres mark
# the joints between segments, coloured by the continuity class that
# `cgrender info scenes/bezier_curves.yaml` prints for each joint:
#
#   green  C1    same end point and same derivative, a_n - a_{n-1} = b_1 - b_0 (scaled by
#                degree: n (a_n - a_{n-1}) = m (b_1 - b_0))
#   amber  G1    same end point, tangents parallel and pointing the same way
#   red    C0    same end point only (a kink)
#   purple none  the chain is broken (a marker at each of the two ends)
#
# Rows, top to bottom: three cubics joined C1; three cubics joined G1 (collinear legs of
# unequal length); three cubics joined C0; mixed degrees (line -> quadratic C1, quadratic
# -> quartic G1, then a gap before a last cubic).
render: {width: 480, height: 360, background: [0.06, 0.07, 0.1], ssaa: 2, shading: phong,
         spp: 2, mode: whitted, shadows: false}
camera: {position: [0, 0.6, 7.2], look_at: [0, -0.25, 0], fov: 44}
lights:
  - {type: ambient, intensity: [0.15, 0.15, 0.15]}
  - {type: point, position: [-2, 4, 8], intensity: [60, 60, 60]}
  - {type: directional, direction: [0.3, -0.5, -1], intensity: [0.4, 0.4, 0.4]}
materials:
  tube: {ka: [0.55, 0.75, 0.95], kd: [0.55, 0.75, 0.95], ks: [0.5, 0.5, 0.5], shininess: 64}
objects:
  - name: C1 chain
    curve:
      - [[-3, 1.2], [-2.5, 2.0], [-1.5, 2.0], [-1, 1.5]]
      - [[-1, 1.5], [-0.5, 1.0], [0.5, 1.0], [1, 1.5]]
      - [[1, 1.5], [1.5, 2.0], [2.5, 2.0], [3, 1.2]]
    radius: 0.04
    show_control_polygon: true
    show_joints: true
    joint_radius: 0.1
    control_radius: 0.016
    material: tube
  - name: G1 chain
    curve:
      - [[-3, 0], [-2.5, 0.8], [-1.5, 0.8], [-1, 0.3]]
      - [[-1, 0.3], [-0.8, 0.1], [0.5, -0.2], [1, 0.3]]
      - [[1, 0.3], [1.8, 1.1], [2.5, 0.8], [3, 0]]
    radius: 0.04
    show_control_polygon: true
    show_joints: true
    joint_radius: 0.1
    control_radius: 0.016
    material: tube
  - name: C0 chain
    curve:
      - [[-3, -1.2], [-2.5, -0.4], [-1.5, -0.4], [-1, -0.9]]
      - [[-1, -0.9], [-0.2, -0.3], [0.4, -1.5], [1, -0.9]]
      - [[1, -0.9], [1.5, -1.6], [2.5, -0.4], [3, -1.2]]
    radius: 0.04
    show_control_polygon: true
    show_joints: true
    joint_radius: 0.1
    control_radius: 0.016
    material: tube
  - name: mixed degrees
    curve:
      - [[-3, -2.2], [-2, -1.9]]
      - [[-2, -1.9], [-1.5, -1.75], [-0.5, -2.4]]
      - [[-0.5, -2.4], [-0.2, -2.595], [0.5, -2.6], [0.8, -1.8], [1.5, -2.0]]
      - [[1.9, -2.0], [2.2, -1.6], [2.7, -2.5], [3, -2.1]]
    radius: 0.04
    show_control_polygon: true
    show_joints: true
    joint_radius: 0.1
    control_radius: 0.016
    material: tube
