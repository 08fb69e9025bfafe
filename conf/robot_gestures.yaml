# Root config of `python -m countgrid.robot`: regenerate the gesture table from the robot config.
defaults:
  - robot: icub
  - visual: camera   # the scene the picture scene.png shows (conf/visual/camera.yaml; override as in a run)
  - _self_

# Folder that receives postures.csv, reach.csv and pointing.png; null = the Hydra run directory.
# `output=countgrid/robot` refreshes the table shipped in the package.
output: null

# The robot's choices the paper leaves open (conf/robot_variants.yaml documents each value): the values
# replace keys of robot (conf/robot/icub.yaml). The defaults are the shipped robot, postures.csv.
# `python -m countgrid.robot.tables` writes the shipped tables of the other combinations (countgrid/robot/tables/).
variant:
  base: home            # home | zero | elbow_limit
  line_height: root     # root | hip_joints
  line_centre: midline  # midline | shoulder
  record: simulated     # simulated | solver
  line_front: root      # root | waist | chest
  line_spacing: ends    # ends | cells
  pointing_order: from_base   # from_base | left_to_right
  pca_scaling: centred  # centred | standardised
  pca_fit: postures     # postures | targets

# scene.png: a scene with objects at these locations (0..19), the eye's image of it and its map; null =
# the scene a run with visual=camera draws (locations 1, 4, 5, 11, 17: countgrid/robot/camera.py EXAMPLE).
scene_picture: null

hydra:
  job:
    name: countgrid-robot
    chdir: false
  run:
    dir: outputs/robot/${now:%Y-%m-%d}/${now:%H-%M-%S}
  help:
    app_name: countgrid-robot
    header: |
      countgrid-robot: regenerate the gesture table (postures.csv, reach.csv, pointing.png) from the simulated
      iCub arm, and draw what the robot's eye sees of a scene (scene.png).
      python -m countgrid.robot [robot.<key>=...] [visual.<key>=...] [output=DIR] [scene_picture=[1,4,5]]
    footer: |
      output=countgrid/robot refreshes the table shipped in the package; every key above is documented in
      conf/robot_gestures.yaml, conf/robot/icub.yaml and conf/visual/camera.yaml.
    template: |
      ${hydra.help.header}
      == Config groups (group=option) ==
      ${countgrid_help:groups}

      == Keys (key=value as this command line composes it, (type) and meaning) ==
      ${countgrid_help:keys}

      == Config ==
      $CONFIG
      ${hydra.help.footer}
