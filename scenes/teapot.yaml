# The Utah teapot: Martin Newell's 32 bicubic Bezier patches (public domain; see
# assets/LICENSES.md), tessellated at 16 x 16 cells per patch and welded into one mesh
# (no cracks at patch seams; normals averaged across seams; the lid knob and bottom
# centre, where a patch edge collapses to a point, take the limit normal).  The patch
# data is z-up, so the transform turns +z into +y (rotate -90 degrees about x) and scales
# the 3.15-unit-tall pot by 0.5.  The spout points along +x.
render: {width: 400, height: 300, background: [0.82, 0.86, 0.9], ssaa: 2, shading: phong,
         spp: 2, mode: whitted, shadows: true}
camera: {position: [2.7, 2.0, 3.5], look_at: [0.12, 0.7, 0], fov: 36}
lights:
  - {type: ambient, intensity: [0.12, 0.12, 0.13]}
  - {type: point, position: [3, 6, 4], intensity: [55, 53, 50]}
  - {type: directional, direction: [-0.6, -0.4, -0.5], intensity: [0.25, 0.27, 0.3]}
materials:
  glaze: {ka: [0.6, 0.12, 0.1], kd: [0.6, 0.12, 0.1], ks: [0.6, 0.6, 0.6], shininess: 90}
  floor: {ka: [0.6, 0.6, 0.58], kd: [0.6, 0.6, 0.58], ks: [0.05, 0.05, 0.05], shininess: 8}
objects:
  - name: teapot
    patches: ../assets/teapot_newell.txt
    resolution: 16
    material: glaze
    transform: {rotate: {axis: [1, 0, 0], degrees: -90}, scale: 0.5}
  - {primitive: plane, size: [40, 40], center: [0, 0, 0], material: floor}
