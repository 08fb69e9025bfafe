"""The paper's model and what it learns from, with no knowledge of configs, runs or files of results:
the network (an Elman/Jordan recurrent net of leaky units), its inputs (the visual saliency map, the
trigger, the gesture table's prototypes), its number words, the sub-epochs it is trained and tested on,
the pre-training stages, and the rules that score its outputs."""

