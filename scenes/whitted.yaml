# The classic Whitted scene (Whitted 1980): a mirror sphere and a glass sphere over a
# checkerboard floor.  Render with the ray tracer:
#   cgrender trace scenes/whitted.yaml --spp 4
render: {width: 480, height: 360, background: [0.35, 0.55, 0.9], spp: 4, mode: whitted,
         max_depth: 8, shading: phong}
camera: {position: [0, 1.3, 5.2], look_at: [0, 0.75, 0], fov: 42}
lights:
  - {type: ambient, intensity: [0.08, 0.08, 0.08]}
  - {type: point, position: [-3, 6, 4], intensity: [60, 60, 60]}
materials:
  dark: {ka: [0.6, 0.05, 0.05], kd: [0.6, 0.05, 0.05], ks: [0.1, 0.1, 0.1], shininess: 20}
  light: {ka: [0.9, 0.85, 0.3], kd: [0.9, 0.85, 0.3], ks: [0.1, 0.1, 0.1], shininess: 20}
  mirror: {ka: [0, 0, 0], kd: [0.05, 0.05, 0.05], ks: [0.8, 0.8, 0.8], shininess: 200,
           reflectance: [0.85, 0.85, 0.85]}
  glass: {ka: [0, 0, 0], kd: [0, 0, 0], ks: [0.8, 0.8, 0.8], shininess: 300,
          transmission: [0.95, 0.95, 0.95], ior: 1.5}
objects:
  - {mesh: ../assets/checker_dark.obj, material: dark, transform: {scale: 0.5}}
  - {mesh: ../assets/checker_light.obj, material: light, transform: {scale: 0.5}}
  - {primitive: sphere, radius: 0.75, center: [-0.85, 0.75, -0.6], material: mirror}
  - {primitive: sphere, radius: 0.6, center: [0.75, 0.95, 0.9], material: glass}
