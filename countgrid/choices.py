"""The values a config key can take, by name: what config.validate checks a config against before anything
is trained. They live apart from the modules that act on them (model, training, statistics), which
import torch or pandas, so that checking a config, and a command's --help, imports neither."""

INPUT_BLOCKS = ("trigger", "visual", "gesture")
OUTPUT_BLOCKS = ("numbers", "gestures")
LOOP_FEEDS = ("output", "target")
ACTIVATIONS = ("sigmoid", "tanh")  # model.hidden_activation: torch's functions of these names
DTYPES = ("float32", "float64")    # train.dtype: torch's dtypes of these names (training.DTYPES)
LEVELS = ("greater", "differ", "same")  # a claim's `expect`
