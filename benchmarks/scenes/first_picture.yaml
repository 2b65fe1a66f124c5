# The first-picture scene of the start-up benchmark (benchmarks/bench_startup.py): a
# checker-textured plane, a sphere, a small OBJ and one point light at 160x120.
render: {width: 160, height: 120, background: [0.05, 0.06, 0.08], ssaa: 1, spp: 1}
camera: {position: [0, 1.6, 4.2], look_at: [0, 0.3, 0], fov: 45}
lights:
  - {type: point, position: [2, 4, 3], intensity: [20, 20, 20]}
materials:
  board: {ka: [0.0, 0.0, 0.0], kd: {type: checker, scale: [4, 4], colors: [[0.8, 0.8, 0.8], [0.1, 0.1, 0.1]]}}
  red: {kd: [0.7, 0.1, 0.08], ks: [0.5, 0.5, 0.5], shininess: 64}
  blue: {kd: [0.15, 0.25, 0.7], ks: [0.3, 0.3, 0.3], shininess: 32}
objects:
  - {primitive: plane, size: [6, 6], center: [0, 0, 0], material: board}
  - {primitive: sphere, radius: 0.6, center: [-0.9, 0.6, 0], material: red}
  - {mesh: ../../assets/cube_triangles.obj, material: blue,
     transform: {scale: 0.5, translate: [0.9, 0.5, 0.2]}}
