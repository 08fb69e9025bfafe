# @package _global_
# Study 1 (the paper's Table I): 8 input/output conditions, 68 hidden, lr 0.005 (condition 2: 0.02),
# 20000 sub-epochs, gesture_pad stay. Each cell takes its blocks from conf/condition/<name>.yaml;
# hidden and lr interpolate the model defaults so that model.lr=... still reaches every cell but c2.
defaults:
  - /condition@study.cells.c1.condition: c1
  - /condition@study.cells.c2.condition: c2
  - /condition@study.cells.c3.condition: c3
  - /condition@study.cells.c4.condition: c4
  - /condition@study.cells.c5.condition: c5
  - /condition@study.cells.c6.condition: c6
  - /condition@study.cells.c7.condition: c7
  - /condition@study.cells.c8.condition: c8

study:
  name: "1"
  title: "Study 1: input/output combinations (Table I)"
  cells:
    c1:
      hidden: ${model.hidden}
      lr: ${model.lr}
      paper: {counting: [90.3, 4.9], gestures: null}   # mean, SD
    c2:
      hidden: ${model.hidden}
      lr: 0.02
      paper: {counting: null, gestures: [60.4, 8.7]}   # mean, SD
    c3:
      hidden: ${model.hidden}
      lr: ${model.lr}
      paper: {counting: [86.8, 6.8], gestures: [34.2, 2.9]}   # mean, SD
    c4:
      hidden: ${model.hidden}
      lr: ${model.lr}
      paper: {counting: [84.9, 8.1], gestures: [32.5, 4.0]}   # mean, SD
    c5:
      hidden: ${model.hidden}
      lr: ${model.lr}
      paper: {counting: [97.5, 1.8], gestures: null}   # mean, SD
    c6:
      hidden: ${model.hidden}
      lr: ${model.lr}
      paper: {counting: [96.9, 1.6], gestures: [97.7, 1.9]}   # mean, SD
    c7:
      hidden: ${model.hidden}
      lr: ${model.lr}
      paper: {counting: [96.8, 3.8], gestures: null}   # mean, SD
    c8:
      hidden: ${model.hidden}
      lr: ${model.lr}
      paper: {counting: [98.6, 1.2], gestures: [92.0, 4.4]}   # mean, SD
  claims:   # docs/model.md#the-papers-claims; expect: greater (a > b at p < alpha) | differ | same (p >= alpha)
    - {id: c7_gt_c1, text: "counting: 7 > 1", measure: counting, a: {cell: c7}, b: {cell: c1},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: c8_gt_c3, text: "counting: 8 > 3", measure: counting, a: {cell: c8}, b: {cell: c3},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: c5_gt_c1, text: "counting: 5 > 1", measure: counting, a: {cell: c5}, b: {cell: c1},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: c6_gt_c3, text: "counting: 6 > 3", measure: counting, a: {cell: c6}, b: {cell: c3},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: c4_vs_c3, text: "counting: 4 vs 3 n.s.", measure: counting, a: {cell: c4}, b: {cell: c3},
       expect: same, alpha: 0.05, paper_p: 0.5, source: paper}
