# The same height map (assets/bumps_height.png) on two spheres: bump-mapped on the left
# (only the shading normal changes: a smooth round silhouette), displaced on the right
# (the mesh is tessellated and really moved: a bumpy silhouette).  Bump strength and
# displacement scale are both 0.06 world units per unit of height, so inside the
# silhouettes the shading matches to first order.
render: {width: 320, height: 160, background: [0.12, 0.13, 0.16], ssaa: 2, spp: 4,
         shading: phong, mode: cast, shadows: true}
camera: {position: [0, 0.4, 6], look_at: [0, 0, 0], fov: 32}
lights:
  - {type: ambient, intensity: [0.1, 0.1, 0.1]}
  - {type: point, position: [-3, 4, 5], intensity: [40, 38, 35]}
materials:
  bumped:
    ka: [0.8, 0.45, 0.2]
    kd: [0.8, 0.45, 0.2]
    ks: [0.3, 0.3, 0.3]
    shininess: 30
    bump: {texture: ../assets/bumps_height.png, strength: 0.06}
  displaced:
    ka: [0.8, 0.45, 0.2]
    kd: [0.8, 0.45, 0.2]
    ks: [0.3, 0.3, 0.3]
    shininess: 30
    displacement: {texture: ../assets/bumps_height.png, scale: 0.06, tessellate: 2}
objects:
  - {primitive: sphere, radius: 1, center: [-1.2, 0, 0], segments: 64, material: bumped}
  - {primitive: sphere, radius: 1, center: [1.2, 0, 0], segments: 64, material: displaced}
