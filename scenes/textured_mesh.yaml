# A textured mesh: Keenan Crane's Spot with its own (public-domain) texture, downscaled to
# assets/spot_texture_256.png, on a floor of bevelled tiles drawn by a tangent-space
# normal map (assets/tiles_normal.png) and coloured by a procedural checkerboard.
render: {width: 320, height: 256, background: [0.9, 0.92, 0.95], ssaa: 2, spp: 4,
         shading: phong, mode: whitted, shadows: true}
camera: {position: [2.2, 1.1, 2.4], look_at: [0, 0.05, 0], fov: 40}
lights:
  - {type: ambient, intensity: [0.15, 0.15, 0.16]}
  - {type: point, position: [3, 4, 2], intensity: [26, 25, 23]}
  - {type: directional, direction: [0.5, -0.5, 1], intensity: [0.3, 0.3, 0.33]}
materials:
  spot:
    ka: [0.5, 0.45, 0.45]
    kd: {texture: ../assets/spot_texture_256.png}
    ks: [0.2, 0.2, 0.2]
    shininess: 40
  floor:
    ka: [0.3, 0.3, 0.3]
    kd: {type: checker, scale: [4, 4], colors: [[0.75, 0.72, 0.66], [0.45, 0.5, 0.58]]}
    ks: [0.3, 0.3, 0.3]
    shininess: 60
    normal_map: {texture: ../assets/tiles_normal.png}
objects:
  - {mesh: ../assets/spot.obj, material: spot, transform: {rotate: {axis: [0, 1, 0], degrees: 200}}}
  - {primitive: plane, size: [4, 4], center: [0, -0.737, 0], material: floor}
