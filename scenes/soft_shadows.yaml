# Soft shadows from an area light: a rectangle of light over a sphere and a box.  The
# ray tracer samples a stratified point of the rectangle for each camera sample, so the
# penumbra widens with the light and smooths with --spp; the rasterizer lights with the
# rectangle's centre (no shadows).
#   cgrender trace scenes/soft_shadows.yaml --spp 64
render: {width: 320, height: 240, background: [0.05, 0.05, 0.07], spp: 64, mode: cast,
         shading: phong}
camera: {position: [0, 2.6, 5.0], look_at: [0, 0.4, 0], fov: 40}
lights:
  - {type: ambient, intensity: [0.05, 0.05, 0.05]}
  # a 1.6 x 1.6 panel up and to the front left, facing down (u x v = -y)
  - {type: area, position: [-1.6, 2.6, 1.2], u: [1.6, 0, 0], v: [0, 0, 1.6],
     intensity: [14, 13, 12]}
materials:
  floor: {kd: [0.8, 0.8, 0.8], ks: [0, 0, 0], ka: [0.8, 0.8, 0.8]}
  red: {kd: [0.8, 0.15, 0.1], ks: [0.3, 0.3, 0.3], shininess: 40, ka: [0.8, 0.15, 0.1]}
  blue: {kd: [0.15, 0.25, 0.8], ks: [0.2, 0.2, 0.2], shininess: 20, ka: [0.15, 0.25, 0.8]}
objects:
  - {primitive: plane, size: [8, 8], material: floor}
  - {primitive: sphere, radius: 0.6, center: [-0.8, 0.6, 0.0], material: red}
  - {primitive: box, size: [0.8, 1.2, 0.8], center: [0.9, 0.6, -0.3], material: blue,
     transform: {rotate: {axis: [0, 1, 0], degrees: 30}}}
