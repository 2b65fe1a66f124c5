# The Cornell box (measured geometry in mm, from Cornell's published data; the camera
# as published: 39.3 degree field of view from z = -800) lit by one point light just
# under the ceiling's light patch: hard shadows from the two blocks.
#   cgrender trace scenes/cornell_box.yaml
render: {width: 320, height: 320, background: [0, 0, 0], spp: 4, mode: whitted, shading: flat}
camera: {position: [278, 273, -800], look_at: [278, 273, 0], up: [0, 1, 0], fov: 39.3077,
         near: 1, far: 5000}
lights:
  - {type: ambient, intensity: [0.03, 0.03, 0.03]}
  - {type: point, position: [278, 540, 279.5], intensity: [180000, 165000, 140000]}
materials:
  white: {ka: [0.73, 0.73, 0.7], kd: [0.73, 0.73, 0.7]}
  red: {ka: [0.63, 0.06, 0.05], kd: [0.63, 0.06, 0.05]}
  green: {ka: [0.14, 0.45, 0.09], kd: [0.14, 0.45, 0.09]}
objects:
  - {mesh: ../assets/cornell_floor.obj, material: white}
  - {mesh: ../assets/cornell_ceiling.obj, material: white}
  - {mesh: ../assets/cornell_back_wall.obj, material: white}
  - {mesh: ../assets/cornell_left_wall_red.obj, material: red}
  - {mesh: ../assets/cornell_right_wall_green.obj, material: green}
  - {mesh: ../assets/cornell_short_block.obj, material: white}
  - {mesh: ../assets/cornell_tall_block.obj, material: white}
