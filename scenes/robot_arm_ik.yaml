# A robot arm whose end effector follows a moving target by inverse kinematics.
# The target (red sphere) moves along a cubic (Catmull-Rom) path over 2 s; the IK handle
# rotates shoulder, elbow and wrist (chain 3) with the damped-least-squares solver so the
# tip reaches it.  In `cgrender animate` every frame's IK starts from the previous
# frame's solution, so the arm moves continuously.  Around t = 1.75 s the target leaves
# the arm's reach (2.1 units from the shoulder): the arm stretches towards it and the
# command reports those frames on stderr.
render:
  width: 320
  height: 240
  background: [0.12, 0.13, 0.16]
animation:
  fps: 24
  frames: [0, 47]
camera:
  position: [2.3, 2.2, 3.9]
  look_at: [0.1, 1.0, 0]
  fov: 42
lights:
  - {type: ambient, intensity: [0.18, 0.18, 0.2]}
  - {type: point, position: [4, 6, 5], intensity: [70, 70, 70]}
  - {type: directional, direction: [0.3, -1, -0.4], intensity: [0.4, 0.4, 0.45]}
materials:
  metal: {kd: [0.55, 0.6, 0.7], ks: [0.6, 0.6, 0.6], shininess: 60}
  floor: {kd: [0.5, 0.5, 0.48]}
objects:
  - {name: floor, primitive: plane, size: [8, 8], material: floor}
  - {name: pedestal, primitive: cylinder, radius: 0.35, height: 0.5, center: [0, 0.25, 0],
     material: {kd: [0.25, 0.25, 0.28], ks: [0.3, 0.3, 0.3]}}
  - name: arm
    material: metal
    skeleton:
      joints:
        - {name: base, offset: [0, 0.5, 0]}
        - {name: shoulder, parent: base, offset: [0, 0.1, 0]}
        - {name: elbow, parent: shoulder, offset: [0, 1.0, 0]}
        - {name: wrist, parent: elbow, offset: [0, 0.8, 0]}
        - {name: tip, parent: wrist, offset: [0, 0.3, 0]}
      ik:
        name: reach
        end: tip
        chain: 3
        solver: dls
        target: &path
          interpolation: cubic
          keys:
            - [0.0, [1.2, 0.8, 0.6]]
            - [0.5, [0.6, 1.8, 0.9]]
            - [1.0, [-0.9, 1.2, 0.8]]
            - [1.4, [-1.0, 0.4, -0.9]]
            - [1.75, [2.4, 1.0, 0.2]]
            - [2.0, [1.2, 0.8, 0.6]]
      bone_radius: 0.07
      joint_radius: 0.11
  - name: target
    primitive: sphere
    radius: 0.15
    material: {kd: [0.95, 0.15, 0.1], ks: [0.4, 0.4, 0.4], shininess: 40}
    transform: {translate: *path}
