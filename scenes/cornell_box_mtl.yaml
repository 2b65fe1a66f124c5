# The Cornell box as one OBJ + MTL file (assets/cornell_box.obj, relative face indices,
# usemtl groups): no materials in the scene, the file's own Kd / Ka / Ke are used.
# The light patch is geometry with Ke: it glows (L = ke + Blinn-Phong) in both backends; the
# light itself is a point light just under it.
#   cgrender trace scenes/cornell_box_mtl.yaml
render: {width: 320, height: 320, background: [0, 0, 0], spp: 4, mode: whitted, shading: flat}
camera: {position: [278, 273, -800], look_at: [278, 273, 0], up: [0, 1, 0], fov: 39.3077,
         near: 1, far: 5000}
lights:
  - {type: ambient, intensity: [0.03, 0.03, 0.03]}
  - {type: point, position: [278, 540, 279.5], intensity: [180000, 165000, 140000]}
objects:
  - {mesh: ../assets/cornell_box.obj}
