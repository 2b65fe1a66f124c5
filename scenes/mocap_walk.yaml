# Motion-capture playback: assets/walk.bvh (a 31-joint CMU-style walk, 61 frames at
# 30 fps, 2 s) on a stick figure, resampled to the render's 24 fps by slerp between the
# file's frames.  The file is in CMU units; scale 0.056444 turns them into metres.  The
# figure walks along +z past the camera.
render:
  width: 320
  height: 240
  background: [0.55, 0.65, 0.8]
animation:
  fps: 24
  frames: [0, 48]
camera:
  position: [3.4, 1.25, -0.45]
  look_at: [0.3, 0.66, -0.45]
  fov: 40
lights:
  - {type: ambient, intensity: [0.25, 0.25, 0.28]}
  - {type: point, position: [4, 6, 2], intensity: [40, 39, 36]}
  - {type: directional, direction: [-0.3, -1, 0.2], intensity: [0.4, 0.4, 0.4]}
objects:
  - {name: floor, primitive: plane, size: [10, 10], segments: 10,
     material: {kd: [0.45, 0.45, 0.42]}}
  - name: walker
    material: {kd: [0.9, 0.75, 0.55], ks: [0.3, 0.3, 0.3], shininess: 40}
    skeleton:
      motion: ../assets/walk.bvh
      scale: 0.056444
      root_motion: keep
      bone_radius: 0.025
      joint_radius: 0.04
