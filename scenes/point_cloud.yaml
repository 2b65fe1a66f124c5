# Point clouds: the Stanford bunny as 12,000 points sampled from its surface
# (assets/bunny_points.ply, with normals) and a sphere of 1,500 points with per-point
# colours (assets/color_sphere.xyz).  The rasterizer draws screen-space disk splats
# sized from the world radius; the tracer intersects each point as a small sphere
# through a BVH over the points.
#   cgrender raster scenes/point_cloud.yaml
#   cgrender trace scenes/point_cloud.yaml
render: {width: 400, height: 300, background: [0.6, 0.68, 0.78], ssaa: 2, spp: 1,
         mode: whitted, max_depth: 2, shading: phong}
camera: {position: [0.3, 1.2, 3.4], look_at: [0.15, 0.7, 0], fov: 40}
lights:
  - {type: ambient, intensity: [0.12, 0.12, 0.12]}
  - {type: point, position: [-2.5, 4, 3], intensity: [22, 22, 22]}
materials:
  floor: {ka: [0.5, 0.5, 0.5], kd: [0.5, 0.5, 0.5], ks: [0, 0, 0]}
  bunny: {ka: [0.75, 0.7, 0.6], kd: [0.75, 0.7, 0.6], ks: [0.15, 0.15, 0.15], shininess: 30}
  dots: {ka: [1, 1, 1], kd: [1, 1, 1], ks: [0.2, 0.2, 0.2], shininess: 40}
objects:
  - {primitive: plane, size: [8, 8], material: floor}
  - name: bunny
    points: ../assets/bunny_points.ply
    radius: 0.022
    material: bunny
    transform: {scale: 10, translate: [-0.25, -0.33, 0]}
  - name: dots
    points: ../assets/color_sphere.xyz
    radius: 0.035
    material: dots
    transform: {scale: 0.38, translate: [1.05, 0.4, 0.2]}
