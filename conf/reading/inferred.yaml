# @package _global_
# The inferred reading (docs/model.md#open-questions-and-readings): where the spec reading cannot give the paper's own numbers,
# the alternative the paper's text also allows. It is inferred from the paper's numbers, argued from its
# words below, applied to every cell alike, and never the default. Keys it leaves alone keep the spec
# reading's values (gestures.scale is a sensitivity, not a reading: no posture data say which scale).
scoring:
  # Paper (Evaluation): "As the remaining elements of the sequence are constant ... (as they are
  # repetition of the last element) we will only consider n+1 first elements". The reason given holds
  # under "stay at the last one"; under "go to base" the (n+1)-th target is the home posture, not a
  # pointing. `pointing` scores the steps among the first n+1 whose target is a location: identical to
  # the spec reading under stay, the home step left out under base.
  # Evidence (docs/model.md#open-questions-and-readings, base): Stage 1B 55.8 (spec) / 45.6 (pointing) / paper 45.3.
  gesture_window: pointing
pretrained_lr:
  # Paper (Conclusions): "the learning rate values were chosen using hyper parameter search for each
  # stage of the training"; Stage 2's 0.001 was found for networks whose hidden layer is pre-trained.
  # A 1A-only network has 68 of its 88 hidden units untrained, like the "No" cells, which "run in
  # exactly the same manner as Study 1's trainings" at 0.005. At 0.001 an untrained network reaches
  # 36-37 % counting in 20000 sub-epochs, so the paper's "No vs 1A n.s." (87.9 / 88.5 against 84.9 /
  # 86.8) cannot come from 0.001. 1B and Both keep 0.001.
  # Evidence (docs/model.md#open-questions-and-readings, stay): L_1A / NL_1A counting 50.6, 50.5 (0.001) / 90.6, 87.8 (0.005) /
  # paper 87.9, 88.5.
  recite: no_pretraining
  point: stage2
  both: stage2
