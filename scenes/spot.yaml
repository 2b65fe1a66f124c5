# A real mesh: Keenan Crane's Spot (5,856 triangles, public domain), Phong-shaded with
# area-weighted vertex normals computed from its faces (the OBJ has none).
render: {width: 320, height: 320, background: [0.9, 0.92, 0.95], ssaa: 2, shading: phong}
camera: {position: [2.2, 1.0, 2.4], look_at: [0, 0.1, 0], fov: 38}
lights:
  - {type: ambient, intensity: [0.12, 0.12, 0.14]}
  - {type: point, position: [3, 4, 2], intensity: [26, 25, 23]}
  - {type: directional, direction: [0.5, -0.3, 1], intensity: [0.25, 0.25, 0.3]}
materials:
  hide: {ka: [0.8, 0.75, 0.7], kd: [0.8, 0.75, 0.7], ks: [0.25, 0.25, 0.25], shininess: 40}
objects:
  - {mesh: ../assets/spot.obj, material: hide, transform: {rotate: {axis: [0, 1, 0], degrees: 200}}}
