# @package _global_
# The robot sees (the paper's conclusions: "a more complex visual input"): Study 1's conditions with a
# visual input, 1 (V -> N), 3 (V -> N, G), 4 (V + the gesture loop -> N, G), 7 (V, G -> N) and 8
# (V, G -> N, G), the visual map computed from the iCub's right-eye image of objects on the table
# (visual=camera, conf/visual/camera.yaml) instead of the ideal map. Everything else is Study 1's; the
# paper's Study 1 values are shown beside them. `python -m countgrid +study=camera`
# (visual.scene.jitter=..., visual.camera.noise=... for a harder view).
defaults:
  - /condition@study.cells.c1.condition: c1
  - /condition@study.cells.c3.condition: c3
  - /condition@study.cells.c4.condition: c4
  - /condition@study.cells.c7.condition: c7
  - /condition@study.cells.c8.condition: c8
  - override /visual: camera

study:
  name: camera
  title: "The robot sees: Study 1's visual conditions, the visual map from ${visual.source} (camera: the iCub's eye; ideal: the paper's map)"
  cells:
    c1: {hidden: "${model.hidden}", lr: "${model.lr}", paper: {counting: [90.3, 4.9], gestures: null}}
    c3: {hidden: "${model.hidden}", lr: "${model.lr}", paper: {counting: [86.8, 6.8], gestures: [34.2, 2.9]}}
    c4: {hidden: "${model.hidden}", lr: "${model.lr}", paper: {counting: [84.9, 8.1], gestures: [32.5, 4.0]}}
    c7: {hidden: "${model.hidden}", lr: "${model.lr}", paper: {counting: [96.8, 3.8], gestures: null}}
    c8: {hidden: "${model.hidden}", lr: "${model.lr}", paper: {counting: [98.6, 1.2], gestures: [92.0, 4.4]}}
  claims:
    - {id: c7_gt_c1, text: "counting: 7 > 1", measure: counting, a: {cell: c7}, b: {cell: c1},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: c8_gt_c3, text: "counting: 8 > 3", measure: counting, a: {cell: c8}, b: {cell: c3},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: c4_vs_c3, text: "counting: 4 vs 3 n.s.", measure: counting, a: {cell: c4}, b: {cell: c3},
       expect: same, alpha: 0.05, paper_p: 0.5, source: paper}
