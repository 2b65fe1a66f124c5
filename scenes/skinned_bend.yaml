# A skinned tube bending at a joint: the same mesh, skeleton and automatic weights with
# linear blend skinning (left) and dual-quaternion skinning (right).  The elbow bends to
# 120 degrees and twists 90 degrees about the bone at t = 1 s and straightens again by
# t = 2 s.  LBS blends the matrices, so at the bend the tube loses volume and under the
# twist it pinches towards the bone ("candy wrapper"); DQS blends rigid transforms and
# keeps the cross-section.  The tube is assets/tube.obj (radius 0.3, y in [0, 2]).
render:
  width: 320
  height: 240
  background: [0.1, 0.1, 0.12]
animation:
  fps: 24
  frames: [0, 48]
camera:
  position: [0, 1.5, 5.0]
  look_at: [-0.2, 1.1, 0]
  fov: 40
lights:
  - {type: ambient, intensity: [0.2, 0.2, 0.2]}
  - {type: point, position: [2, 5, 6], intensity: [60, 60, 60]}
  - {type: directional, direction: [-0.5, -0.3, -1], intensity: [0.35, 0.35, 0.35]}
materials:
  lbs: {kd: [0.85, 0.45, 0.2], ks: [0.3, 0.3, 0.3], shininess: 30}
  dqs: {kd: [0.2, 0.55, 0.85], ks: [0.3, 0.3, 0.3], shininess: 30}
objects:
  - name: lbs
    material: lbs
    transform: {translate: [-1.1, 0, 0]}
    skin: &skin
      mesh: ../assets/tube.obj
      method: lbs
      influences: 2
      skeleton:
        joints:
          - {name: root, offset: [0, 0, 0]}
          - name: elbow
            parent: root
            offset: [0, 1, 0]
            rotation:
              interpolation: cubic
              keys:
                - [0, {axis: [0, 0, 1], degrees: 0}]
                - [1, {euler: [0, 90, 120], order: yxz}]
                - [2, {axis: [0, 0, 1], degrees: 0}]
          - {name: tip, parent: elbow, offset: [0, 1, 0]}
  - name: dqs
    material: dqs
    transform: {translate: [1.1, 0, 0]}
    skin:
      <<: *skin
      method: dqs
