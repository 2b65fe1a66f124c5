# A spinning spoked wheel: 8 spokes turning at 2.75 turns per second at 24 fps, i.e.
# 41.25 degrees per frame -- close to the 45-degree spoke spacing, so without motion
# blur the wheel seems to creep slowly backwards (the wagon-wheel illusion).  With
# `cgrender animate scenes/wheel.yaml --backend trace --spp 16 --shutter 0.5` each frame
# integrates half a frame of motion and the spokes smear into a disc.
render:
  width: 320
  height: 240
  background: [0.05, 0.06, 0.08]
  spp: 4
animation:
  fps: 24
  frames: [0, 23]
camera:
  position: [0, 0, 6]
  look_at: [0, 0, 0]
  fov: 40
lights:
  - {type: ambient, intensity: [0.15, 0.15, 0.15]}
  - {type: point, position: [3, 4, 6], intensity: [40, 40, 40]}
materials:
  rim: {kd: [0.75, 0.2, 0.15], ks: [0.3, 0.3, 0.3], shininess: 40}
  spoke: {kd: [0.85, 0.85, 0.8], ks: [0.2, 0.2, 0.2], shininess: 20}
  hub: {kd: [0.2, 0.2, 0.25], ks: [0.5, 0.5, 0.5], shininess: 60}
# Every part turns about -z (clockwise as seen) by the same keyframed angle, offset by its
# place on the wheel; the spin is keyframed as 'degrees' about a fixed axis, which may
# turn more than 180 degrees between two keys (a keyframed whole rotation could not:
# slerp takes the shorter arc).  spoke0 is yellow to show the true direction.
objects:
  - {name: backdrop, primitive: plane, size: [12, 9], material: {kd: [0.35, 0.37, 0.4]},
     transform: {translate: [0, 0, -0.6], rotate: {axis: [1, 0, 0], degrees: 90}}}
  - {name: hub, primitive: cylinder, radius: 0.22, height: 0.24, material: hub,
     transform: {rotate: {axis: [1, 0, 0], degrees: 90}}}
  - {name: spoke0, primitive: box, size: [0.09, 1.3, 0.08], center: [0, 0.8, 0], material: {kd: [0.9, 0.75, 0.1], ks: [0.2, 0.2, 0.2]},
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 0], [1, 990]]}}}}
  - {name: spoke1, primitive: box, size: [0.09, 1.3, 0.08], center: [0, 0.8, 0], material: spoke,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 45], [1, 1035]]}}}}
  - {name: spoke2, primitive: box, size: [0.09, 1.3, 0.08], center: [0, 0.8, 0], material: spoke,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 90], [1, 1080]]}}}}
  - {name: spoke3, primitive: box, size: [0.09, 1.3, 0.08], center: [0, 0.8, 0], material: spoke,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 135], [1, 1125]]}}}}
  - {name: spoke4, primitive: box, size: [0.09, 1.3, 0.08], center: [0, 0.8, 0], material: spoke,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 180], [1, 1170]]}}}}
  - {name: spoke5, primitive: box, size: [0.09, 1.3, 0.08], center: [0, 0.8, 0], material: spoke,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 225], [1, 1215]]}}}}
  - {name: spoke6, primitive: box, size: [0.09, 1.3, 0.08], center: [0, 0.8, 0], material: spoke,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 270], [1, 1260]]}}}}
  - {name: spoke7, primitive: box, size: [0.09, 1.3, 0.08], center: [0, 0.8, 0], material: spoke,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 315], [1, 1305]]}}}}
  - {name: rim0, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 7.5], [1, 997.5]]}}}}
  - {name: rim1, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 22.5], [1, 1012.5]]}}}}
  - {name: rim2, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 37.5], [1, 1027.5]]}}}}
  - {name: rim3, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 52.5], [1, 1042.5]]}}}}
  - {name: rim4, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 67.5], [1, 1057.5]]}}}}
  - {name: rim5, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 82.5], [1, 1072.5]]}}}}
  - {name: rim6, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 97.5], [1, 1087.5]]}}}}
  - {name: rim7, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 112.5], [1, 1102.5]]}}}}
  - {name: rim8, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 127.5], [1, 1117.5]]}}}}
  - {name: rim9, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 142.5], [1, 1132.5]]}}}}
  - {name: rim10, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 157.5], [1, 1147.5]]}}}}
  - {name: rim11, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 172.5], [1, 1162.5]]}}}}
  - {name: rim12, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 187.5], [1, 1177.5]]}}}}
  - {name: rim13, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 202.5], [1, 1192.5]]}}}}
  - {name: rim14, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 217.5], [1, 1207.5]]}}}}
  - {name: rim15, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 232.5], [1, 1222.5]]}}}}
  - {name: rim16, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 247.5], [1, 1237.5]]}}}}
  - {name: rim17, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 262.5], [1, 1252.5]]}}}}
  - {name: rim18, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 277.5], [1, 1267.5]]}}}}
  - {name: rim19, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 292.5], [1, 1282.5]]}}}}
  - {name: rim20, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 307.5], [1, 1297.5]]}}}}
  - {name: rim21, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 322.5], [1, 1312.5]]}}}}
  - {name: rim22, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 337.5], [1, 1327.5]]}}}}
  - {name: rim23, primitive: box, size: [0.4029, 0.16, 0.18], center: [0, 1.5, 0], material: rim,
     transform: {rotate: {axis: [0, 0, -1], degrees: {keys: [[0, 352.5], [1, 1342.5]]}}}}
