# @package _global_
# Continuous time (the paper's conclusions: "due to the RNN implementation of discrete time the synchrony
# between gestures and number words produced is easily obtained"): Study 1's conditions 3 (V -> N, G),
# 4 (V + the gesture loop -> N, G) and 8 (V, G -> N, G) with leaky-integrator hidden units of time
# constant tau = 1 (today's units), 2 and 4, every step of a sequence lasting 3 network steps
# (train.substeps), so that a word can come before, with or after the gesture of its step: the report's
# synchrony section gives the lag. The paper's Study 1 values are shown beside the tau = 1 cells, its
# conditions run with substeps. `python -m countgrid +study=continuous`.
defaults:
  - /condition@study.cells.c3_tau1.condition: c3
  - /condition@study.cells.c3_tau2.condition: c3
  - /condition@study.cells.c3_tau4.condition: c3
  - /condition@study.cells.c4_tau1.condition: c4
  - /condition@study.cells.c4_tau2.condition: c4
  - /condition@study.cells.c4_tau4.condition: c4
  - /condition@study.cells.c8_tau1.condition: c8
  - /condition@study.cells.c8_tau2.condition: c8
  - /condition@study.cells.c8_tau4.condition: c8

train:
  substeps: 3

study:
  name: continuous
  title: "Continuous time: Study 1's conditions 3, 4 and 8 with leaky units (tau 1, 2, 4), 3 substeps a step"
  cells:
    c3_tau1: {hidden: "${model.hidden}", lr: "${model.lr}", tau: 1.0, paper: {counting: [86.8, 6.8], gestures: [34.2, 2.9]}}
    c3_tau2: {hidden: "${model.hidden}", lr: "${model.lr}", tau: 2.0}
    c3_tau4: {hidden: "${model.hidden}", lr: "${model.lr}", tau: 4.0}
    c4_tau1: {hidden: "${model.hidden}", lr: "${model.lr}", tau: 1.0, paper: {counting: [84.9, 8.1], gestures: [32.5, 4.0]}}
    c4_tau2: {hidden: "${model.hidden}", lr: "${model.lr}", tau: 2.0}
    c4_tau4: {hidden: "${model.hidden}", lr: "${model.lr}", tau: 4.0}
    c8_tau1: {hidden: "${model.hidden}", lr: "${model.lr}", tau: 1.0, paper: {counting: [98.6, 1.2], gestures: [92.0, 4.4]}}
    c8_tau2: {hidden: "${model.hidden}", lr: "${model.lr}", tau: 2.0}
    c8_tau4: {hidden: "${model.hidden}", lr: "${model.lr}", tau: 4.0}
