"""The values a config key can take, by name: what config.validate checks a config against before anything
is trained. They live apart from the modules that act on them (model, training, statistics), which
import torch or pandas, so that checking a config, and a command's --help, imports neither."""

INPUT_BLOCKS = ("trigger", "visual", "gesture")
OUTPUT_BLOCKS = ("numbers", "gestures")
LOOP_FEEDS = ("output", "target")
ACTIVATIONS = ("sigmoid", "tanh")  # model.hidden_activation: torch's functions of these names
DTYPES = ("float32", "float64")    # train.dtype: torch's dtypes of these names (training.DTYPES)
LEVELS = ("greater", "differ", "same")  # a claim's `expect`
MEASURES = ("counting", "gestures")  # the two scores, one per output block
# Which steps of a sequence with n objects its gesture score counts:
#   n_plus_1: the first n+1 (the default, docs/model.md#scoring); n: the first n (the pointing steps only);
#   pointing: those of the first n+1 whose target is a location (= n_plus_1 under stay, where the
#     (n+1)-th target repeats the last location; = n under base, where it is the home posture);
#   all: every step.
GESTURE_WINDOWS = ("n_plus_1", "pointing", "n", "all")
MAX_OUTPUTS = 64  # the compiled core's output columns (core.cpp's MAX_OUTPUTS): number units and gesture components
# How to install what parallel=dask needs (pyproject.toml's optional extra `cluster`).
CLUSTER_EXTRA = "pip install 'countgrid[cluster]' (dask, distributed, dask-jobqueue)"
