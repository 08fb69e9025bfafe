# visual=ideal (the default): the paper's saliency map (docs/model.md#sequences-and-targets), 1/n at each object's location.
# visual=camera (camera.yaml) computes the map from what the iCub's eye sees of real objects instead.
source: ideal
