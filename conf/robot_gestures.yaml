# Root config of `python -m countgrid.robot`: regenerate the gesture table from the robot config.
defaults:
  - robot: icub
  - _self_

# Folder that receives postures.csv, reach.csv and pointing.png; null = the Hydra run directory.
# `output=countgrid/robot` refreshes the table shipped in the package.
output: null

hydra:
  job:
    name: countgrid-robot
    chdir: false
  run:
    dir: outputs/robot/${now:%Y-%m-%d}/${now:%H-%M-%S}
