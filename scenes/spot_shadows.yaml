# A real mesh with shadows: Spot standing on a floor beside a mirror ball, ray traced
# with shadow rays from a point and a directional light.
#   cgrender trace scenes/spot_shadows.yaml
render: {width: 400, height: 300, background: [0.75, 0.82, 0.9], spp: 4, mode: whitted}
camera: {position: [2.4, 1.4, 2.8], look_at: [0, 0.0, 0], fov: 40}
lights:
  - {type: ambient, intensity: [0.15, 0.15, 0.17]}
  - {type: point, position: [2, 4, 1.5], intensity: [24, 23, 21]}
  - {type: directional, direction: [-0.6, -1, -0.4], intensity: [0.35, 0.35, 0.4]}
materials:
  hide: {ka: [0.8, 0.75, 0.7], kd: [0.8, 0.75, 0.7], ks: [0.25, 0.25, 0.25], shininess: 40}
  floor: {ka: [0.5, 0.5, 0.5], kd: [0.6, 0.6, 0.58], ks: [0, 0, 0]}
  chrome: {ka: [0, 0, 0], kd: [0.05, 0.05, 0.05], ks: [0.5, 0.5, 0.5], shininess: 300,
           reflectance: [0.8, 0.8, 0.8]}
objects:
  - {mesh: ../assets/spot.obj, material: hide, transform: {rotate: {axis: [0, 1, 0], degrees: 200}}}
  - {primitive: plane, size: [8, 8], center: [0, -0.737, 0], material: floor}
  - {primitive: sphere, radius: 0.3, center: [0.9, -0.437, -0.5], material: chrome}
