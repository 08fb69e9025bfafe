"""The values a config key can take, by name: what config.validate checks a config against before anything
is trained. They live apart from the modules that act on them (model, training, statistics), which
import torch or pandas, so that checking a config, and a command's --help, imports neither."""

INPUT_BLOCKS = ("trigger", "visual", "gesture")
OUTPUT_BLOCKS = ("numbers", "gestures")
LOOP_FEEDS = ("output", "target")
# model.loop_start: the Jordan loop's input at t = 0: the padding's trigger-off gesture (zero under stay, the
# base under base) | zero under both paddings
LOOP_STARTS = ("pad", "zero")
# model.loop_gradient: whether back-propagation runs through the Jordan loop fed by the network's own output
# (through: a closed loop) or stops at the looped input (stopped: the copy treated as an input)
LOOP_GRADIENTS = ("through", "stopped")
# model.recurrent_init: the context (hidden -> hidden) weights' initialiser: Glorot-uniform like every other
# kernel | orthogonal (Keras' recurrent layers' default)
RECURRENT_INITS = ("glorot_uniform", "orthogonal")
# train.loss: how the two output blocks' squared errors make the loss: their sum over units, steps and
# sequences | each block's mean over them, the means summed (Keras' compile(loss='mse') with two outputs)
LOSSES = ("sum", "mean")
# train.adam_eps_form: where Adam adds train.adam_eps: to the bias-corrected root of the second moment
# (algorithm_1: Kingma and Ba's Algorithm 1, torch's Adam) | to the uncorrected one ("epsilon hat", the formula
# before their Section 2.1: TensorFlow's and Keras' Adam)
ADAM_EPS_FORMS = ("algorithm_1", "epsilon_hat")
# study.stage2.stage_networks: whether Stage 2's cells with and without the gesture loop start from the same
# stage networks (shared) or each loop variant from stage networks of its own (per_loop)
STAGE_NETWORKS = ("shared", "per_loop")
ACTIVATIONS = ("sigmoid", "tanh")  # model.hidden_activation: torch's functions of these names
DTYPES = ("float32", "float64")    # train.dtype: torch's dtypes of these names (training.DTYPES)
LEVELS = ("greater", "differ", "same")  # a claim's `expect`
CLAIM_SOURCES = ("paper", "user")  # a claim's `source`: the paper's own claim, or the study's author's
MEASURES = ("counting", "gestures")  # the two scores, one per output block
# Which steps of a sequence with n objects its gesture score counts:
#   n_plus_1: the first n+1 (the default, docs/model.md#scoring); n: the first n (the pointing steps only);
#   pointing: those of the first n+1 whose target is a location (= n_plus_1 under stay, where the
#     (n+1)-th target repeats the last location; = n under base, where it is the home posture);
#   all: every step.
GESTURE_WINDOWS = ("n_plus_1", "pointing", "n", "all")
# How a step's number word is read (scoring.word_rule): most_active (the most active unit, if it exceeds the
# threshold; the default) | every_unit (each unit on its own side of the threshold: the word's unit above,
# every other below; two or more above is no word).
WORD_RULES = ("most_active", "every_unit")
# Which prototypes a gesture output is read among (scoring.gesture_prototypes): all (the 20 locations, the base
# and the zero gesture; the default) | targets (those due at some scored step: the locations, and the base
# under base padding).
GESTURE_PROTOTYPES = ("all", "targets")
MAX_OUTPUTS = 64  # the compiled core's output columns (core.cpp's MAX_OUTPUTS): number units and gesture components
# How to install what parallel=dask needs (pyproject.toml's optional extra `cluster`).
CLUSTER_EXTRA = "pip install 'countgrid[cluster]' (dask, distributed, dask-jobqueue, cryptography)"
