# Three triangles overlapping cyclically: red over green over blue over red.  No single
# depth per triangle orders them, so the painter's algorithm paints one overlap wrong;
# the Z-buffer resolves every sample by its own depth.
#   cgrender raster scenes/painter_vs_zbuffer.yaml --visibility zbuffer
#   cgrender raster scenes/painter_vs_zbuffer.yaml --visibility painter
render: {width: 240, height: 240, background: [0.95, 0.95, 0.92], ssaa: 2, shading: flat,
         visibility: zbuffer}
camera: {position: [0, 0, 4], look_at: [0, 0, 0], fov: 45}
lights:
  - {type: ambient, intensity: [1, 1, 1]}
materials:
  red: {ka: [0.8, 0.1, 0.1], kd: [0, 0, 0]}
  green: {ka: [0.1, 0.6, 0.15], kd: [0, 0, 0]}
  blue: {ka: [0.1, 0.2, 0.8], kd: [0, 0, 0]}
objects:
  - {mesh: ../assets/cyclic_a.obj, material: red}
  - {mesh: ../assets/cyclic_b.obj, material: green}
  - {mesh: ../assets/cyclic_c.obj, material: blue}
