# @package _global_
# The spec reading (docs/model.md, the default): each of the paper's open questions answered once,
# from its words. It sets the keys every reading sets, to the values conf/config.yaml documents.
scoring:
  # "we will only consider n+1 first elements of the sequence, where n is the number of counted
  # objects" (Evaluation), under both paddings.
  gesture_window: n_plus_1
pretrained_lr:
  # "the learning rate was again chosen ... and set to 0.001" (Stage 2): one rate for every pre-trained cell.
  recite: stage2
  point: stage2
  both: stage2
