# Texture filtering on a grazing checkerboard (assets/checker_512.png: 128 x 128 cells of
# 4 x 4 texels, tiled 4 x 4 times on a 64 x 64 plane seen from 0.6 above it).  Render
# with each filter to compare (tests/test_scenes.py has one reference per filter):
#   cgrender raster scenes/texture_filtering.yaml --texture-filter nearest      # moire
#   cgrender raster scenes/texture_filtering.yaml --texture-filter bilinear     # moire
#   cgrender raster scenes/texture_filtering.yaml --texture-filter trilinear    # grey blur
#   cgrender raster scenes/texture_filtering.yaml --texture-filter anisotropic  # sharp
render: {width: 320, height: 160, background: [0.55, 0.65, 0.8], ssaa: 1, spp: 1,
         shading: phong, mode: cast, shadows: false}
camera: {position: [0, 0.6, 6], look_at: [0, 0.25, 0], fov: 50, far: 200}
lights:
  - {type: ambient, intensity: [0.3, 0.3, 0.3]}
  - {type: directional, direction: [0.2, -1, -0.3], intensity: [0.8, 0.8, 0.8]}
materials:
  board:
    ka: [0.3, 0.3, 0.3]
    kd: {texture: ../assets/checker_512.png, filter: trilinear, wrap: repeat}
objects:
  # four tiles of the texture side by side, each plane with uvs [0, 1]^2
  - {primitive: plane, size: [32, 32], center: [-16, 0, -10], material: board}
  - {primitive: plane, size: [32, 32], center: [16, 0, -10], material: board}
  - {primitive: plane, size: [32, 32], center: [-16, 0, -42], material: board}
  - {primitive: plane, size: [32, 32], center: [16, 0, -42], material: board}
