# Blinn-Phong parameters: shininess p grows left to right (4, 16, 64, 256, 1024),
# specular ks grows bottom to top (0.15, 0.45, 0.9); kd is the same everywhere.
# Seen through an orthographic camera so every sphere has the same size.
render: {width: 500, height: 300, background: [0.03, 0.03, 0.035], ssaa: 2, shading: phong}
camera: {type: orthographic, position: [0, 0, 10], look_at: [0, 0, 0], up: [0, 1, 0], height: 3.3, near: 1, far: 20}
lights:
  - {type: ambient, intensity: [0.05, 0.05, 0.05]}
  - {type: point, position: [-4, 5, 8], intensity: [90, 90, 90]}
materials:
  m00: {ka: [0.5, 0.12, 0.1], kd: [0.5, 0.12, 0.1], ks: [0.15, 0.15, 0.15], shininess: 4}
  m01: {ka: [0.5, 0.12, 0.1], kd: [0.5, 0.12, 0.1], ks: [0.15, 0.15, 0.15], shininess: 16}
  m02: {ka: [0.5, 0.12, 0.1], kd: [0.5, 0.12, 0.1], ks: [0.15, 0.15, 0.15], shininess: 64}
  m03: {ka: [0.5, 0.12, 0.1], kd: [0.5, 0.12, 0.1], ks: [0.15, 0.15, 0.15], shininess: 256}
  m04: {ka: [0.5, 0.12, 0.1], kd: [0.5, 0.12, 0.1], ks: [0.15, 0.15, 0.15], shininess: 1024}
  m10: {ka: [0.5, 0.12, 0.1], kd: [0.5, 0.12, 0.1], ks: [0.45, 0.45, 0.45], shininess: 4}
  m11: {ka: [0.5, 0.12, 0.1], kd: [0.5, 0.12, 0.1], ks: [0.45, 0.45, 0.45], shininess: 16}
  m12: {ka: [0.5, 0.12, 0.1], kd: [0.5, 0.12, 0.1], ks: [0.45, 0.45, 0.45], shininess: 64}
  m13: {ka: [0.5, 0.12, 0.1], kd: [0.5, 0.12, 0.1], ks: [0.45, 0.45, 0.45], shininess: 256}
  m14: {ka: [0.5, 0.12, 0.1], kd: [0.5, 0.12, 0.1], ks: [0.45, 0.45, 0.45], shininess: 1024}
  m20: {ka: [0.5, 0.12, 0.1], kd: [0.5, 0.12, 0.1], ks: [0.9, 0.9, 0.9], shininess: 4}
  m21: {ka: [0.5, 0.12, 0.1], kd: [0.5, 0.12, 0.1], ks: [0.9, 0.9, 0.9], shininess: 16}
  m22: {ka: [0.5, 0.12, 0.1], kd: [0.5, 0.12, 0.1], ks: [0.9, 0.9, 0.9], shininess: 64}
  m23: {ka: [0.5, 0.12, 0.1], kd: [0.5, 0.12, 0.1], ks: [0.9, 0.9, 0.9], shininess: 256}
  m24: {ka: [0.5, 0.12, 0.1], kd: [0.5, 0.12, 0.1], ks: [0.9, 0.9, 0.9], shininess: 1024}
objects:
  - {primitive: sphere, radius: 0.45, center: [-2.10, -1.05, 0], segments: 48, material: m00}
  - {primitive: sphere, radius: 0.45, center: [-1.05, -1.05, 0], segments: 48, material: m01}
  - {primitive: sphere, radius: 0.45, center: [0.00, -1.05, 0], segments: 48, material: m02}
  - {primitive: sphere, radius: 0.45, center: [1.05, -1.05, 0], segments: 48, material: m03}
  - {primitive: sphere, radius: 0.45, center: [2.10, -1.05, 0], segments: 48, material: m04}
  - {primitive: sphere, radius: 0.45, center: [-2.10, 0.00, 0], segments: 48, material: m10}
  - {primitive: sphere, radius: 0.45, center: [-1.05, 0.00, 0], segments: 48, material: m11}
  - {primitive: sphere, radius: 0.45, center: [0.00, 0.00, 0], segments: 48, material: m12}
  - {primitive: sphere, radius: 0.45, center: [1.05, 0.00, 0], segments: 48, material: m13}
  - {primitive: sphere, radius: 0.45, center: [2.10, 0.00, 0], segments: 48, material: m14}
  - {primitive: sphere, radius: 0.45, center: [-2.10, 1.05, 0], segments: 48, material: m20}
  - {primitive: sphere, radius: 0.45, center: [-1.05, 1.05, 0], segments: 48, material: m21}
  - {primitive: sphere, radius: 0.45, center: [0.00, 1.05, 0], segments: 48, material: m22}
  - {primitive: sphere, radius: 0.45, center: [1.05, 1.05, 0], segments: 48, material: m23}
  - {primitive: sphere, radius: 0.45, center: [2.10, 1.05, 0], segments: 48, material: m24}
