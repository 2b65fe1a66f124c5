# A creature changing expression: blend shapes (glTF morph targets) and a skin, played
# from the file's own clip.  assets/creature_face.glb (tools/make_face.py) holds a head
# with three morph targets (smile, open, blink) and a two-joint neck/head skin; its clip
# "Expressions" runs neutral -> smile (1 s) -> surprised, mouth open (2 s) -> blink (3 s)
# -> neutral (4 s) while the head nods and turns.  Blend shapes are applied before the
# skin; the targets carry no normals, so normals are recomputed every frame.  The left
# creature plays the file's clip; the right one is the same file in its rest pose with its
# blend-shape weights keyed in this scene (keyframe tracks, like any number here).
render:
  width: 320
  height: 240
  background: [0.12, 0.12, 0.16]
  ssaa: 2
animation:
  fps: 12
  frames: [0, 48]
camera:
  position: [0, 0.2, 5.2]
  look_at: [0, 0, 0]
  fov: 40
lights:
  - {type: ambient, intensity: [0.18, 0.18, 0.2]}
  - {type: point, position: [2.5, 3, 5], intensity: [45, 45, 45]}
  - {type: directional, direction: [0.6, -0.2, -1], intensity: [0.3, 0.3, 0.35]}
materials:
  skin: {kd: [0.35, 0.7, 0.35], ks: [0.25, 0.25, 0.25], shininess: 25}
  keyed: {kd: [0.75, 0.45, 0.7], ks: [0.25, 0.25, 0.25], shininess: 25}
objects:
  - name: clip
    material: skin
    transform: {translate: [-1.15, 0, 0]}
    mesh: ../assets/creature_face.glb
    animation: {clip: Expressions, wrap: loop}
  - name: keyed
    material: keyed
    transform: {translate: [1.15, 0, 0], rotate: {axis: [0, 1, 0], degrees: -15}}
    mesh: ../assets/creature_face.glb
    blend_shapes:
      smile: {keys: [[0, 0], [1, 0], [2, 1], [3, 1], [4, 0]]}
      open: {keys: [[0, 0], [1, 0.6], [2, 0], [4, 0]]}
      blink: {weight: {keys: [[0, 1], [1, 0], [3, 0], [4, 1]]}}
