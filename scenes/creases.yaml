# Semi-sharp creases (DeRose, Kass and Truong 1998; OpenSubdiv's rules): one cube control
# mesh, Catmull-Clark at level 4, four ways.  From the left:
#   smooth     no tags: the cube rounds towards its limit surface;
#   s = 1      every edge sharpness 1: sharp for one level, then smooth (rounded edges);
#   s = 2.5    every edge sharpness 2.5: sharp for two levels, then a blend (tighter edges);
#   tagged     assets/creased_cube.obj's own `t crease` lines: the four top edges
#              infinitely sharp, the four vertical edges semi-sharp (1.5), the bottom
#              edges smooth -- a hard rim on top, softer verticals, a round bottom.
render: {width: 800, height: 300, background: [0.92, 0.93, 0.95], ssaa: 2, shading: phong}
camera: {position: [0, 3.2, 10.5], look_at: [0, -0.1, 0], fov: 26}
lights:
  - {type: ambient, intensity: [0.15, 0.15, 0.17]}
  - {type: point, position: [-5, 9, 10], intensity: [170, 165, 155]}
  - {type: directional, direction: [0.7, -0.3, -1], intensity: [0.35, 0.35, 0.4]}
materials:
  smooth: {ka: [0.5, 0.5, 0.48], kd: [0.5, 0.5, 0.48], ks: [0.6, 0.6, 0.6], shininess: 120}
  semi: {ka: [0.45, 0.6, 0.85], kd: [0.45, 0.6, 0.85], ks: [0.5, 0.5, 0.5], shininess: 90}
  sharp: {ka: [0.85, 0.55, 0.45], kd: [0.85, 0.55, 0.45], ks: [0.5, 0.5, 0.5], shininess: 90}
objects:
  - {name: smooth, mesh: ../assets/creased_cube.obj, material: smooth,
     # the file's tags, replaced: no creases are added and every file crease is overridden
     subdivide: {scheme: catmull-clark, levels: 4,
                 creases: [[2, 3, 0], [3, 7, 0], [7, 6, 0], [6, 2, 0],
                           [0, 3, 0], [1, 2, 0], [5, 6, 0], [4, 7, 0]]},
     transform: {scale: 0.85, rotate: &turn {axis: [0, 1, 0], degrees: 30}, translate: [-3.9, 0, 0]}}
  - {name: s1, mesh: ../assets/creased_cube.obj, material: semi,
     subdivide: {scheme: catmull-clark, levels: 4,
                 creases: [[0, 1, 1], [1, 2, 1], [2, 3, 1], [3, 0, 1], [4, 5, 1], [5, 6, 1],
                           [6, 7, 1], [7, 4, 1], [0, 4, 1], [1, 5, 1], [2, 6, 1], [3, 7, 1]]},
     transform: {scale: 0.85, rotate: *turn, translate: [-1.3, 0, 0]}}
  - {name: s2.5, mesh: ../assets/creased_cube.obj, material: semi,
     subdivide: {scheme: catmull-clark, levels: 4,
                 creases: [[0, 1, 2.5], [1, 2, 2.5], [2, 3, 2.5], [3, 0, 2.5], [4, 5, 2.5],
                           [5, 6, 2.5], [6, 7, 2.5], [7, 4, 2.5], [0, 4, 2.5], [1, 5, 2.5],
                           [2, 6, 2.5], [3, 7, 2.5]]},
     transform: {scale: 0.85, rotate: *turn, translate: [1.3, 0, 0]}}
  - {name: tagged, mesh: ../assets/creased_cube.obj, material: sharp,
     subdivide: {scheme: catmull-clark, levels: 4},
     transform: {scale: 0.85, rotate: *turn, translate: [3.9, 0, 0]}}
