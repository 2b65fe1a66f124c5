# Aliasing: a checkerboard floor receding to a grazing angle and a fan of needle-thin
# triangles.  At --ssaa 1 the far squares break into moire and the needles into
# disconnected dashes; at --ssaa 4 (16 samples per pixel) both resolve to smooth grey
# and continuous lines.
#   cgrender raster scenes/aliasing.yaml --ssaa 1 -o aliasing_ssaa1.png
#   cgrender raster scenes/aliasing.yaml --ssaa 4 -o aliasing_ssaa4.png
render: {width: 320, height: 200, background: [0.55, 0.65, 0.8], ssaa: 4, shading: flat}
camera: {position: [0, 0.35, 4.2], look_at: [0, 0.05, -4], fov: 50}
lights:
  - {type: ambient, intensity: [1, 1, 1]}
materials:
  dark: {ka: [0.03, 0.03, 0.03], kd: [0, 0, 0], ks: [0, 0, 0]}
  light: {ka: [0.9, 0.9, 0.9], kd: [0, 0, 0], ks: [0, 0, 0]}
  needle: {ka: [0.8, 0.1, 0.05], kd: [0, 0, 0], ks: [0, 0, 0]}
objects:
  - {mesh: ../assets/checker_dark.obj, material: dark, transform: {scale: [0.3, 1, 0.6]}}
  - {mesh: ../assets/checker_light.obj, material: light, transform: {scale: [0.3, 1, 0.6]}}
  - {mesh: ../assets/thin_fan.obj, material: needle,
     transform: {scale: 0.32, translate: [0.95, 0.62, 1.8]}}
