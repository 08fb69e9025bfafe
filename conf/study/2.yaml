# @package _global_
# Study 2 (the paper's Tables II and III): conditions 4 (L, gesture loop) and 3 (NL, no loop), each with
# pre-training No / 1A (recite) / 1B (point) / Both, under the chosen gesture_pad (stay or base).
# Pre-trained Stage 2 networks have the hidden units of the stages in `stage2.order` concatenated
# ([20 from 1A | 68 from 1B] = 88), lr 0.001; 'No' uses the Study 1 settings (68 hidden, lr 0.005).
# Paper values are given per gesture_pad; the report shows those of the run's padding.
defaults:
  - /condition@study.cells.L_No.condition: c4
  - /condition@study.cells.L_1A.condition: c4
  - /condition@study.cells.L_1B.condition: c4
  - /condition@study.cells.L_Both.condition: c4
  - /condition@study.cells.NL_No.condition: c3
  - /condition@study.cells.NL_1A.condition: c3
  - /condition@study.cells.NL_1B.condition: c3
  - /condition@study.cells.NL_Both.condition: c3
  - /pretrain@study.stages.recite: recite
  - /pretrain@study.stages.point: point

study:
  name: "2"
  title: "Study 2: pre-training stages and gesture padding (Tables II and III)"
  stage2:
    order: [recite, point]   # hidden units of a pre-trained network, block by block, in this order
    lr: 0.001
  stages:
    point:
      paper: {counting: null, gestures: {stay: [60.4, 8.7], base: [45.3, 4.0]}}
  cells:
    L_No:
      pretrain: []
      hidden: ${model.hidden}
      lr: ${model.lr}
      paper: {counting: {stay: [84.9, 8.1], base: [85.0, 11.7]},
              gestures: {stay: [32.5, 4.0], base: [24.2, 2.2]}}
    L_1A:
      pretrain: [recite]
      lr: ${study.stage2.lr}
      paper: {counting: {stay: [87.9, 5.9], base: [89.7, 5.4]},
              gestures: {stay: [33.0, 2.9], base: [25.2, 2.5]}}
    L_1B:
      pretrain: [point]
      lr: ${study.stage2.lr}
      paper: {counting: {stay: [95.0, 2.4], base: [99.1, 1.4]},
              gestures: {stay: [43.0, 2.9], base: [44.2, 2.4]}}
    L_Both:
      pretrain: [recite, point]
      lr: ${study.stage2.lr}
      paper: {counting: {stay: [97.5, 1.3], base: [99.6, 0.4]},
              gestures: {stay: [64.8, 2.3], base: [56.5, 2.3]}}
    NL_No:
      pretrain: []
      hidden: ${model.hidden}
      lr: ${model.lr}
      paper: {counting: {stay: [86.8, 6.8], base: [87.4, 7.9]},
              gestures: {stay: [34.2, 2.9], base: [26.7, 2.8]}}
    NL_1A:
      pretrain: [recite]
      lr: ${study.stage2.lr}
      paper: {counting: {stay: [88.5, 5.2], base: [87.4, 6.4]},
              gestures: {stay: [34.8, 2.1], base: [25.4, 1.8]}}
    NL_1B:
      pretrain: [point]
      lr: ${study.stage2.lr}
      paper: {counting: {stay: [95.9, 2.6], base: [99.0, 0.9]},
              gestures: {stay: [45.3, 2.4], base: [45.2, 2.8]}}
    NL_Both:
      pretrain: [recite, point]
      lr: ${study.stage2.lr}
      paper: {counting: {stay: [97.8, 1.0], base: [99.5, 0.6]},
              gestures: {stay: [65.1, 3.1], base: [56.9, 2.2]}}
