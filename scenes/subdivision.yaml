# Subdivision surfaces: the `subdivide` key on mesh and primitive objects.
#
# Top row:    Loop at levels 0, 1, 2, 3 on Keenan Crane's Spot control mesh (180 faces:
#             triangles, quads and pentagons, fan-triangulated to 372 triangles for Loop).
# Middle row: Catmull-Clark at levels 0, 1, 2, 3 on the same control mesh (its own
#             polygons; level 0 is the control mesh itself).
# Bottom row: why Loop is preferred on triangle meshes, at level 3.  From the left:
#             Catmull-Clark on a regular quad torus (assets/torus_quads.obj, every vertex
#             of valence 4: a bicubic B-spline surface, smooth highlights); Catmull-Clark
#             on the same torus with each quad split into two triangles
#             (assets/torus_triangles.obj): every triangle's face point becomes a
#             valence-3 and every old vertex a valence-6 extraordinary point, and the
#             highlights ripple; Loop on that triangle torus (valence 6 is Loop's regular
#             valence: smooth again); and Catmull-Clark on the box primitive (6 quads,
#             eight valence-3 corners) rounding towards its limit surface.
# Level 0 shows the control mesh with smooth (area-weighted) vertex normals.
render: {width: 800, height: 600, background: [0.92, 0.93, 0.95], ssaa: 2, shading: phong}
camera: {type: orthographic, position: [0, 0, 20], look_at: [0, 0, 0], height: 6.4}
lights:
  - {type: ambient, intensity: [0.15, 0.15, 0.17]}
  - {type: point, position: [-4, 8, 12], intensity: [160, 156, 148]}
  - {type: directional, direction: [0.6, -0.2, -1], intensity: [0.35, 0.35, 0.4]}
materials:
  loop: {ka: [0.85, 0.55, 0.45], kd: [0.85, 0.55, 0.45], ks: [0.45, 0.45, 0.45], shininess: 60}
  cc: {ka: [0.45, 0.6, 0.85], kd: [0.45, 0.6, 0.85], ks: [0.45, 0.45, 0.45], shininess: 60}
  grey: {ka: [0.5, 0.5, 0.48], kd: [0.5, 0.5, 0.48], ks: [0.8, 0.8, 0.8], shininess: 200}
objects:
  # Spot's head points along +z: turn it to face right and a little towards the camera
  - {name: loop-0, mesh: ../assets/spot_control_mesh.obj, material: loop,
     subdivide: {scheme: loop, levels: 0}, transform: {rotate: &spot {euler: [10, 70, 0], order: yxz}, translate: [-3, 2.1, 0]}}
  - {name: loop-1, mesh: ../assets/spot_control_mesh.obj, material: loop,
     subdivide: {scheme: loop, levels: 1}, transform: {rotate: *spot, translate: [-1, 2.1, 0]}}
  - {name: loop-2, mesh: ../assets/spot_control_mesh.obj, material: loop,
     subdivide: {scheme: loop, levels: 2}, transform: {rotate: *spot, translate: [1, 2.1, 0]}}
  - {name: loop-3, mesh: ../assets/spot_control_mesh.obj, material: loop,
     subdivide: {scheme: loop, levels: 3}, transform: {rotate: *spot, translate: [3, 2.1, 0]}}
  - {name: cc-0, mesh: ../assets/spot_control_mesh.obj, material: cc,
     subdivide: {scheme: catmull-clark, levels: 0}, transform: {rotate: *spot, translate: [-3, 0, 0]}}
  - {name: cc-1, mesh: ../assets/spot_control_mesh.obj, material: cc,
     subdivide: {scheme: catmull-clark, levels: 1}, transform: {rotate: *spot, translate: [-1, 0, 0]}}
  - {name: cc-2, mesh: ../assets/spot_control_mesh.obj, material: cc,
     subdivide: {scheme: catmull-clark, levels: 2}, transform: {rotate: *spot, translate: [1, 0, 0]}}
  - {name: cc-3, mesh: ../assets/spot_control_mesh.obj, material: cc,
     subdivide: {scheme: catmull-clark, levels: 3}, transform: {rotate: *spot, translate: [3, 0, 0]}}
  - {name: cc-quad-torus, mesh: ../assets/torus_quads.obj, material: grey,
     subdivide: {scheme: catmull-clark, levels: 3},
     transform: {scale: 0.6, rotate: &tilt {axis: [1, 0, 0], degrees: 55}, translate: [-3, -2.15, 0]}}
  - {name: cc-triangle-torus, mesh: ../assets/torus_triangles.obj, material: grey,
     subdivide: {scheme: catmull-clark, levels: 3},
     transform: {scale: 0.6, rotate: *tilt, translate: [-1, -2.15, 0]}}
  - {name: loop-triangle-torus, mesh: ../assets/torus_triangles.obj, material: grey,
     subdivide: {scheme: loop, levels: 3},
     transform: {scale: 0.6, rotate: *tilt, translate: [1, -2.15, 0]}}
  - {name: cc-box, primitive: box, size: [1.3, 1.3, 1.3], material: grey,
     subdivide: {scheme: catmull-clark, levels: 3},
     transform: {rotate: {euler: [35, 40, 0], order: yxz}, translate: [3, -2.15, 0]}}
