# The README's showcase: Keenan Crane's Spot on a checkerboard floor with the four
# primitives, lit by an ambient, a point and a directional light, 2x2 supersampled.
render: {width: 640, height: 400, background: [0.02, 0.025, 0.04], ssaa: 2, shading: phong,
         visibility: zbuffer, output: ../out/showcase.png}
camera: {type: perspective, position: [2.6, 1.5, 3.4], look_at: [0.1, 0.05, 0], up: [0, 1, 0], fov: 40}
lights:
  - {type: ambient, intensity: [0.06, 0.06, 0.07]}
  - {type: point, position: [2.5, 4.0, 3.0], intensity: [22, 21, 19]}
  - {type: directional, direction: [1, -1.5, -0.6], intensity: [0.35, 0.38, 0.45]}
materials:
  spot: {kd: [0.85, 0.55, 0.35], ka: [0.85, 0.55, 0.35], ks: [0.35, 0.35, 0.35], shininess: 48}
  dark: {kd: [0.08, 0.08, 0.1], ka: [0.08, 0.08, 0.1], ks: [0.2, 0.2, 0.2], shininess: 96}
  light: {kd: [0.75, 0.75, 0.72], ka: [0.75, 0.75, 0.72], ks: [0.2, 0.2, 0.2], shininess: 96}
  red: {kd: [0.7, 0.08, 0.06], ka: [0.7, 0.08, 0.06], ks: [0.6, 0.6, 0.6], shininess: 128}
  blue: {kd: [0.1, 0.2, 0.7], ka: [0.1, 0.2, 0.7], ks: [0.4, 0.4, 0.4], shininess: 32}
  green: {kd: [0.15, 0.55, 0.2], ka: [0.15, 0.55, 0.2], ks: [0.3, 0.3, 0.3], shininess: 16}
objects:
  - {mesh: ../assets/spot.obj, material: spot, name: spot,
     transform: {rotate: {axis: [0, 1, 0], degrees: 245}}}
  - {mesh: ../assets/checker_dark.obj, material: dark, name: floor_dark,
     transform: {scale: 0.25, translate: [0, -0.737, 0]}}
  - {mesh: ../assets/checker_light.obj, material: light, name: floor_light,
     transform: {scale: 0.25, translate: [0, -0.737, 0]}}
  - {primitive: sphere, radius: 0.35, center: [1.25, -0.387, 0.55], segments: 64, material: red}
  - {primitive: box, size: [0.5, 0.5, 0.5], center: [-1.15, -0.487, 0.2], material: blue,
     transform: {rotate: {axis: [0, 1, 0], degrees: 25}}}
  - {primitive: cylinder, radius: 0.22, height: 0.9, center: [0.95, -0.287, -0.9], material: green}
