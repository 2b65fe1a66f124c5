# Implicit surfaces and constructive solid geometry.
# Left: the textbook CSG object, (box minus sphere) intersected with a sphere.
# Middle: a smooth union of a torus and a capsule (polynomial smin, k = 0.25).
# Right: an algebraic surface, the "rounded cube" x^4 + y^4 + z^4 = 2 * 0.35^4 (a
# superellipsoid), half mirror.  The tracer sphere-traces the fields; the rasterizer draws their
# marching-cubes meshes (resolution per object).
#   cgrender trace scenes/csg.yaml
#   cgrender raster scenes/csg.yaml
render: {width: 480, height: 300, background: [0.55, 0.65, 0.8], spp: 1, ssaa: 2,
         mode: whitted, max_depth: 4, shading: phong}
camera: {position: [0, 1.6, 5.0], look_at: [0, 0.55, 0], fov: 40}
lights:
  - {type: ambient, intensity: [0.1, 0.1, 0.1]}
  - {type: point, position: [-3, 5, 4], intensity: [45, 45, 45]}
materials:
  floor: {ka: [0.5, 0.5, 0.45], kd: [0.5, 0.5, 0.45], ks: [0.05, 0.05, 0.05]}
  red: {ka: [0.7, 0.15, 0.1], kd: [0.7, 0.15, 0.1], ks: [0.4, 0.4, 0.4], shininess: 40}
  green: {ka: [0.15, 0.6, 0.25], kd: [0.15, 0.6, 0.25], ks: [0.4, 0.4, 0.4], shininess: 40}
  chrome: {ka: [0.05, 0.05, 0.1], kd: [0.1, 0.1, 0.15], ks: [0.7, 0.7, 0.7], shininess: 120,
           reflectance: [0.5, 0.5, 0.5]}
objects:
  - {primitive: plane, size: [10, 10], material: floor}
  - name: csg
    material: red
    resolution: 96
    transform: {translate: [-1.45, 0.62, 0], rotate: {axis: [0, 1, 0], degrees: 30}}
    implicit:
      intersection:
        - difference:
            - box: {size: [1.0, 1.0, 1.0]}
            - sphere: {radius: 0.62}
        - sphere: {radius: 0.7}
  - name: blend
    material: green
    resolution: 96
    transform: {translate: [0, 0.6, -0.3]}
    implicit:
      smooth_union:
        - torus: {major: 0.45, minor: 0.14}
          transform: {rotate: {axis: [1, 0, 0], degrees: 90}}
        - capsule: {a: [0, -0.55, 0], b: [0, 0.55, 0], radius: 0.12}
      k: 0.25
  - name: algebraic
    material: chrome
    resolution: 80
    bounds: [[-0.5, -0.5, -0.5], [0.5, 0.5, 0.5]]
    transform: {translate: [1.45, 0.48, 0.1], rotate: {axis: [0, 1, 0], degrees: -25}}
    implicit: {expression: "x^4 + y^4 + z^4 - 2 * 0.35^4"}
