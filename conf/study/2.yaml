# @package _global_
# Study 2 (the paper's Tables II and III): conditions 4 (L, gesture loop) and 3 (NL, no loop), each with
# pre-training No / 1A (recite) / 1B (point) / Both, under the chosen gesture_pad (stay or base).
# Pre-trained Stage 2 networks have the hidden units of the stages in `stage2.order` concatenated
# ([20 from 1A | 68 from 1B] = 88) and take one of `stage2.rates` by what they were pre-trained with
# (the root key pretrained_lr: 0.001 for all under the spec reading); 'No' uses the Study 1 settings
# (68 hidden, lr 0.005).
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
    # the rates a pre-trained cell can take; which one each cell takes is the root key pretrained_lr
    # (conf/config.yaml), which a reading may set (conf/reading/)
    rates: {stage2: "${study.stage2.lr}", no_pretraining: "${model.lr}"}
    # shared: repetition k of the L and the NL cells starts from the same repetition-k stage networks |
    # per_loop: each loop variant from stage networks of its own (stage cells 1A_L, 1A_NL, 1B_L, 1B_NL)
    stage_networks: shared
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
      lr: ${study.stage2.rates[${pretrained_lr.recite}]}
      paper: {counting: {stay: [87.9, 5.9], base: [89.7, 5.4]},
              gestures: {stay: [33.0, 2.9], base: [25.2, 2.5]}}
    L_1B:
      pretrain: [point]
      lr: ${study.stage2.rates[${pretrained_lr.point}]}
      paper: {counting: {stay: [95.0, 2.4], base: [99.1, 1.4]},
              gestures: {stay: [43.0, 2.9], base: [44.2, 2.4]}}
    L_Both:
      pretrain: [recite, point]
      lr: ${study.stage2.rates[${pretrained_lr.both}]}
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
      lr: ${study.stage2.rates[${pretrained_lr.recite}]}
      paper: {counting: {stay: [88.5, 5.2], base: [87.4, 6.4]},
              gestures: {stay: [34.8, 2.1], base: [25.4, 1.8]}}
    NL_1B:
      pretrain: [point]
      lr: ${study.stage2.rates[${pretrained_lr.point}]}
      paper: {counting: {stay: [95.9, 2.6], base: [99.0, 0.9]},
              gestures: {stay: [45.3, 2.4], base: [45.2, 2.8]}}
    NL_Both:
      pretrain: [recite, point]
      lr: ${study.stage2.rates[${pretrained_lr.both}]}
      paper: {counting: {stay: [97.8, 1.0], base: [99.5, 0.6]},
              gestures: {stay: [65.1, 3.1], base: [56.9, 2.2]}}
  claims:   # docs/model.md#the-papers-claims; expect: greater (a > b at p < alpha) | differ | same (p >= alpha)
    - {id: count_SL_No_1A, text: "counting S+L: No vs 1A n.s.", measure: counting, a: {cell: L_No, gesture_pad: stay}, b: {cell: L_1A, gesture_pad: stay},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: count_SL_1B_No, text: "counting S+L: 1B > No", measure: counting, a: {cell: L_1B, gesture_pad: stay}, b: {cell: L_No, gesture_pad: stay},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: count_SL_Both_1A, text: "counting S+L: Both > 1A", measure: counting, a: {cell: L_Both, gesture_pad: stay}, b: {cell: L_1A, gesture_pad: stay},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: count_SL_Both_1B, text: "counting S+L: Both > 1B", measure: counting, a: {cell: L_Both, gesture_pad: stay}, b: {cell: L_1B, gesture_pad: stay},
       expect: greater, alpha: 0.05, paper_p: 0.0017, source: paper}
    - {id: count_SNL_No_1A, text: "counting S+NL: No vs 1A n.s.", measure: counting, a: {cell: NL_No, gesture_pad: stay}, b: {cell: NL_1A, gesture_pad: stay},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: count_SNL_1B_No, text: "counting S+NL: 1B > No", measure: counting, a: {cell: NL_1B, gesture_pad: stay}, b: {cell: NL_No, gesture_pad: stay},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: count_SNL_Both_1A, text: "counting S+NL: Both > 1A", measure: counting, a: {cell: NL_Both, gesture_pad: stay}, b: {cell: NL_1A, gesture_pad: stay},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: count_SNL_Both_1B, text: "counting S+NL: Both > 1B", measure: counting, a: {cell: NL_Both, gesture_pad: stay}, b: {cell: NL_1B, gesture_pad: stay},
       expect: greater, alpha: 0.05, paper_p: 0.02, source: paper}
    - {id: count_BL_No_1A, text: "counting B+L: No vs 1A n.s.", measure: counting, a: {cell: L_No, gesture_pad: base}, b: {cell: L_1A, gesture_pad: base},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: count_BL_1B_No, text: "counting B+L: 1B > No", measure: counting, a: {cell: L_1B, gesture_pad: base}, b: {cell: L_No, gesture_pad: base},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: count_BL_Both_1A, text: "counting B+L: Both > 1A", measure: counting, a: {cell: L_Both, gesture_pad: base}, b: {cell: L_1A, gesture_pad: base},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: count_BL_Both_1B, text: "counting B+L: Both vs 1B n.s.", measure: counting, a: {cell: L_Both, gesture_pad: base}, b: {cell: L_1B, gesture_pad: base},
       expect: same, alpha: 0.05, paper_p: 0.19, source: paper}
    - {id: count_BNL_No_1A, text: "counting B+NL: No vs 1A n.s.", measure: counting, a: {cell: NL_No, gesture_pad: base}, b: {cell: NL_1A, gesture_pad: base},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: count_BNL_1B_No, text: "counting B+NL: 1B > No", measure: counting, a: {cell: NL_1B, gesture_pad: base}, b: {cell: NL_No, gesture_pad: base},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: count_BNL_Both_1A, text: "counting B+NL: Both > 1A", measure: counting, a: {cell: NL_Both, gesture_pad: base}, b: {cell: NL_1A, gesture_pad: base},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: count_BNL_Both_1B, text: "counting B+NL: Both vs 1B n.s.", measure: counting, a: {cell: NL_Both, gesture_pad: base}, b: {cell: NL_1B, gesture_pad: base},
       expect: same, alpha: 0.05, paper_p: 0.11, source: paper}
    - {id: count_S_No_L_NL, text: "counting S, No: L vs NL n.s.", measure: counting, a: {cell: L_No, gesture_pad: stay}, b: {cell: NL_No, gesture_pad: stay},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: count_S_1A_L_NL, text: "counting S, 1A: L vs NL n.s.", measure: counting, a: {cell: L_1A, gesture_pad: stay}, b: {cell: NL_1A, gesture_pad: stay},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: count_S_1B_L_NL, text: "counting S, 1B: L vs NL n.s.", measure: counting, a: {cell: L_1B, gesture_pad: stay}, b: {cell: NL_1B, gesture_pad: stay},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: count_S_Both_L_NL, text: "counting S, Both: L vs NL n.s.", measure: counting, a: {cell: L_Both, gesture_pad: stay}, b: {cell: NL_Both, gesture_pad: stay},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: count_B_No_L_NL, text: "counting B, No: L vs NL n.s.", measure: counting, a: {cell: L_No, gesture_pad: base}, b: {cell: NL_No, gesture_pad: base},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: count_B_1A_L_NL, text: "counting B, 1A: L vs NL n.s.", measure: counting, a: {cell: L_1A, gesture_pad: base}, b: {cell: NL_1A, gesture_pad: base},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: count_B_1B_L_NL, text: "counting B, 1B: L vs NL n.s.", measure: counting, a: {cell: L_1B, gesture_pad: base}, b: {cell: NL_1B, gesture_pad: base},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: count_B_Both_L_NL, text: "counting B, Both: L vs NL n.s.", measure: counting, a: {cell: L_Both, gesture_pad: base}, b: {cell: NL_Both, gesture_pad: base},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: count_L_No_B_S, text: "counting L, No: B vs S n.s.", measure: counting, a: {cell: L_No, gesture_pad: base}, b: {cell: L_No, gesture_pad: stay},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: count_L_1A_B_S, text: "counting L, 1A: B vs S n.s.", measure: counting, a: {cell: L_1A, gesture_pad: base}, b: {cell: L_1A, gesture_pad: stay},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: count_L_1B_B_S, text: "counting L, 1B: B > S", measure: counting, a: {cell: L_1B, gesture_pad: base}, b: {cell: L_1B, gesture_pad: stay},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: count_L_Both_B_S, text: "counting L, Both: B > S", measure: counting, a: {cell: L_Both, gesture_pad: base}, b: {cell: L_Both, gesture_pad: stay},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: count_NL_No_B_S, text: "counting NL, No: B vs S n.s.", measure: counting, a: {cell: NL_No, gesture_pad: base}, b: {cell: NL_No, gesture_pad: stay},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: count_NL_1A_B_S, text: "counting NL, 1A: B vs S n.s.", measure: counting, a: {cell: NL_1A, gesture_pad: base}, b: {cell: NL_1A, gesture_pad: stay},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: count_NL_1B_B_S, text: "counting NL, 1B: B > S", measure: counting, a: {cell: NL_1B, gesture_pad: base}, b: {cell: NL_1B, gesture_pad: stay},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: count_NL_Both_B_S, text: "counting NL, Both: B > S", measure: counting, a: {cell: NL_Both, gesture_pad: base}, b: {cell: NL_Both, gesture_pad: stay},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: gest_SL_No_1A, text: "gestures S+L: No vs 1A n.s.", measure: gestures, a: {cell: L_No, gesture_pad: stay}, b: {cell: L_1A, gesture_pad: stay},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: gest_SL_1B_No, text: "gestures S+L: 1B > No", measure: gestures, a: {cell: L_1B, gesture_pad: stay}, b: {cell: L_No, gesture_pad: stay},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: gest_SL_Both_1A, text: "gestures S+L: Both > 1A", measure: gestures, a: {cell: L_Both, gesture_pad: stay}, b: {cell: L_1A, gesture_pad: stay},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: gest_SL_Both_1B, text: "gestures S+L: Both > 1B", measure: gestures, a: {cell: L_Both, gesture_pad: stay}, b: {cell: L_1B, gesture_pad: stay},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: gest_SNL_No_1A, text: "gestures S+NL: No vs 1A n.s.", measure: gestures, a: {cell: NL_No, gesture_pad: stay}, b: {cell: NL_1A, gesture_pad: stay},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: gest_SNL_1B_No, text: "gestures S+NL: 1B > No", measure: gestures, a: {cell: NL_1B, gesture_pad: stay}, b: {cell: NL_No, gesture_pad: stay},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: gest_SNL_Both_1A, text: "gestures S+NL: Both > 1A", measure: gestures, a: {cell: NL_Both, gesture_pad: stay}, b: {cell: NL_1A, gesture_pad: stay},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: gest_SNL_Both_1B, text: "gestures S+NL: Both > 1B", measure: gestures, a: {cell: NL_Both, gesture_pad: stay}, b: {cell: NL_1B, gesture_pad: stay},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: gest_BL_No_1A, text: "gestures B+L: No vs 1A n.s.", measure: gestures, a: {cell: L_No, gesture_pad: base}, b: {cell: L_1A, gesture_pad: base},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: gest_BL_1B_No, text: "gestures B+L: 1B > No", measure: gestures, a: {cell: L_1B, gesture_pad: base}, b: {cell: L_No, gesture_pad: base},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: gest_BL_Both_1A, text: "gestures B+L: Both > 1A", measure: gestures, a: {cell: L_Both, gesture_pad: base}, b: {cell: L_1A, gesture_pad: base},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: gest_BL_Both_1B, text: "gestures B+L: Both > 1B", measure: gestures, a: {cell: L_Both, gesture_pad: base}, b: {cell: L_1B, gesture_pad: base},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: gest_BNL_No_1A, text: "gestures B+NL: No vs 1A n.s.", measure: gestures, a: {cell: NL_No, gesture_pad: base}, b: {cell: NL_1A, gesture_pad: base},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: gest_BNL_1B_No, text: "gestures B+NL: 1B > No", measure: gestures, a: {cell: NL_1B, gesture_pad: base}, b: {cell: NL_No, gesture_pad: base},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: gest_BNL_Both_1A, text: "gestures B+NL: Both > 1A", measure: gestures, a: {cell: NL_Both, gesture_pad: base}, b: {cell: NL_1A, gesture_pad: base},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: gest_BNL_Both_1B, text: "gestures B+NL: Both > 1B", measure: gestures, a: {cell: NL_Both, gesture_pad: base}, b: {cell: NL_1B, gesture_pad: base},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: gest_S_No_NL_L, text: "gestures S, No: L vs NL n.s.", measure: gestures, a: {cell: NL_No, gesture_pad: stay}, b: {cell: L_No, gesture_pad: stay},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: gest_S_1A_NL_L, text: "gestures S, 1A: L vs NL n.s.", measure: gestures, a: {cell: NL_1A, gesture_pad: stay}, b: {cell: L_1A, gesture_pad: stay},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: gest_S_1B_NL_L, text: "gestures S, 1B: NL > L", measure: gestures, a: {cell: NL_1B, gesture_pad: stay}, b: {cell: L_1B, gesture_pad: stay},
       expect: greater, alpha: 0.05, paper_p: 0.036, source: paper}
    - {id: gest_S_Both_NL_L, text: "gestures S, Both: L vs NL n.s.", measure: gestures, a: {cell: NL_Both, gesture_pad: stay}, b: {cell: L_Both, gesture_pad: stay},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: gest_B_No_NL_L, text: "gestures B, No: NL > L", measure: gestures, a: {cell: NL_No, gesture_pad: base}, b: {cell: L_No, gesture_pad: base},
       expect: greater, alpha: 0.05, paper_p: 0.016, source: paper}
    - {id: gest_B_1A_NL_L, text: "gestures B, 1A: L vs NL n.s.", measure: gestures, a: {cell: NL_1A, gesture_pad: base}, b: {cell: L_1A, gesture_pad: base},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: gest_B_1B_NL_L, text: "gestures B, 1B: L vs NL n.s.", measure: gestures, a: {cell: NL_1B, gesture_pad: base}, b: {cell: L_1B, gesture_pad: base},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: gest_B_Both_NL_L, text: "gestures B, Both: L vs NL n.s.", measure: gestures, a: {cell: NL_Both, gesture_pad: base}, b: {cell: L_Both, gesture_pad: base},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: gest_L_No_S_B, text: "gestures L, No: S > B", measure: gestures, a: {cell: L_No, gesture_pad: stay}, b: {cell: L_No, gesture_pad: base},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: gest_L_1A_S_B, text: "gestures L, 1A: S > B", measure: gestures, a: {cell: L_1A, gesture_pad: stay}, b: {cell: L_1A, gesture_pad: base},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: gest_L_1B_S_B, text: "gestures L, 1B: S vs B n.s.", measure: gestures, a: {cell: L_1B, gesture_pad: stay}, b: {cell: L_1B, gesture_pad: base},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: gest_L_Both_S_B, text: "gestures L, Both: S > B", measure: gestures, a: {cell: L_Both, gesture_pad: stay}, b: {cell: L_Both, gesture_pad: base},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: gest_NL_No_S_B, text: "gestures NL, No: S > B", measure: gestures, a: {cell: NL_No, gesture_pad: stay}, b: {cell: NL_No, gesture_pad: base},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: gest_NL_1A_S_B, text: "gestures NL, 1A: S > B", measure: gestures, a: {cell: NL_1A, gesture_pad: stay}, b: {cell: NL_1A, gesture_pad: base},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: gest_NL_1B_S_B, text: "gestures NL, 1B: S vs B n.s.", measure: gestures, a: {cell: NL_1B, gesture_pad: stay}, b: {cell: NL_1B, gesture_pad: base},
       expect: same, alpha: 0.05, paper_p: null, source: paper}
    - {id: gest_NL_Both_S_B, text: "gestures NL, Both: S > B", measure: gestures, a: {cell: NL_Both, gesture_pad: stay}, b: {cell: NL_Both, gesture_pad: base},
       expect: greater, alpha: 0.001, paper_p: null, source: paper}
    - {id: cross_Both_B_gt_c7_1A, text: "counting: Study 2 Both, B (NL) > condition 7 with 1A under S", measure: counting, a: {cell: NL_Both, gesture_pad: base}, b: {cell: c7_1A, gesture_pad: stay},
       expect: greater, alpha: 0.05, paper_p: 0.0033, source: paper}
