# Shading frequency on a low-poly sphere (16 x 8 segments): render it three times,
#   cgrender raster scenes/shading_modes.yaml --shading flat     (one colour per face)
#   cgrender raster scenes/shading_modes.yaml --shading gouraud  (vertex colours, interpolated)
#   cgrender raster scenes/shading_modes.yaml --shading phong    (normals interpolated, lit per pixel)
# Flat shows the facets, Gouraud smears and loses the highlight between vertices,
# Phong keeps a round highlight on the same coarse geometry.
render: {width: 320, height: 240, background: [0.04, 0.04, 0.05], ssaa: 2, shading: phong}
camera: {position: [0, 0.4, 3.2], look_at: [0, 0, 0], fov: 40}
lights:
  - {type: ambient, intensity: [0.05, 0.05, 0.05]}
  - {type: point, position: [2, 3, 4], intensity: [30, 30, 30]}
materials:
  gold: {ka: [0.6, 0.45, 0.1], kd: [0.6, 0.45, 0.1], ks: [0.8, 0.8, 0.8], shininess: 60}
objects:
  - {primitive: sphere, radius: 1.0, segments: 16, material: gold}
