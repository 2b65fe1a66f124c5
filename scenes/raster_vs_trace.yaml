# Local shading only (no shadows, reflection or refraction): the rasterizer and the ray
# tracer agree up to silhouette pixels, with the same Z and N.  Compare
#   cgrender raster scenes/raster_vs_trace.yaml --ssaa 1 -o r.png
#   cgrender trace  scenes/raster_vs_trace.yaml --mode cast --spp 1 --no-shadows -o t.png
#   cgrender compare r.png t.png --min-psnr 30
render: {width: 320, height: 240, background: [0.1, 0.1, 0.12], ssaa: 1, spp: 1, mode: cast,
         shadows: false, shading: phong}
camera: {position: [1.5, 1.2, 3.4], look_at: [0, 0.1, 0], fov: 40}
lights:
  - {type: ambient, intensity: [0.08, 0.08, 0.08]}
  - {type: point, position: [3, 4, 3], intensity: [30, 30, 30]}
  - {type: directional, direction: [-0.3, -1, -0.5], intensity: [0.3, 0.3, 0.3]}
materials:
  red: {ka: [0.7, 0.1, 0.1], kd: [0.7, 0.1, 0.1], ks: [0.5, 0.5, 0.5], shininess: 64}
  grey: {ka: [0.5, 0.5, 0.5], kd: [0.5, 0.5, 0.5], ks: [0.1, 0.1, 0.1], shininess: 16}
  blue: {ka: [0.1, 0.2, 0.7], kd: [0.1, 0.2, 0.7], ks: [0.3, 0.3, 0.3], shininess: 32}
objects:
  - {primitive: sphere, radius: 0.6, center: [-0.4, 0.1, 0], segments: 128, material: red}
  - {primitive: box, size: [0.6, 0.6, 0.6], center: [0.7, -0.2, 0.3], material: blue,
     transform: {rotate: {axis: [0, 1, 0], degrees: 30}}}
  - {primitive: plane, size: [6, 6], center: [0, -0.5, 0], material: grey}
