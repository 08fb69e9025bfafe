# The iCub right arm (kinematic version 1, as in iCub_SIM) with torso, pointing at the 20 visual
# locations. Sources for every number: docs/robot.md (sections in brackets).
# `python -m countgrid.robot` regenerates countgrid/robot/postures.csv from this config.
name: icub_right_arm_v1   # the robot description's name (a label; nothing reads it)

# Standard DH rows, chain order [1a]: a, d [m], alpha [rad], offset [deg].
dh:
  torso_pitch:    [0.032,      0.0,      1.5707963267948966,   0.0]
  torso_roll:     [0.0,       -0.0055,   1.5707963267948966, -90.0]
  torso_yaw:      [-0.0233647, -0.1433,  1.5707963267948966, -105.0]
  shoulder_pitch: [0.0,       -0.10774,  1.5707963267948966, -90.0]
  shoulder_roll:  [0.0,        0.0,     -1.5707963267948966, -90.0]
  shoulder_yaw:   [-0.015,    -0.15228, -1.5707963267948966, -105.0]
  elbow:          [0.015,      0.0,      1.5707963267948966,   0.0]
  wrist_prosup:   [0.0,       -0.1373,   1.5707963267948966, -90.0]
  wrist_pitch:    [0.0,        0.0,      1.5707963267948966,  90.0]
  wrist_yaw:      [0.0625,     0.016,    0.0,                 180.0]

# Joints the Cartesian solver moves (the paper: torso pitch and yaw, shoulder, elbow) [5b].
# The others stay fixed at `fixed` (degrees).
controlled: [torso_pitch, torso_yaw, shoulder_pitch, shoulder_roll, shoulder_yaw, elbow]
fixed: {torso_roll: 0.0, wrist_prosup: 0.0, wrist_pitch: 0.0, wrist_yaw: 0.0}   # the other joints' angles, degrees

# iCub_SIM control-board limits, degrees [1b].
limits:
  torso_pitch: [-10.0, 70.0]
  torso_yaw: [-50.0, 50.0]
  shoulder_pitch: [-95.0, 10.0]
  shoulder_roll: [0.0, 160.8]
  shoulder_yaw: [-37.0, 80.0]
  elbow: [15.5, 106.0]

# Base ("home") posture, degrees: iCub_SIM start-up home, torso 0, arm (-25, 20, 0, 50) [3].
base:
  torso_pitch: 0.0
  torso_yaw: 0.0
  shoulder_pitch: -25.0
  shoulder_roll: 20.0
  shoulder_yaw: 0.0
  elbow: 50.0

# The target line in the root frame (x backward, y to the robot's right, z up), metres [4].
targets:
  count: 20         # locations on the line, evenly spaced (train.locations)
  x: -0.30          # the line's x (backward), m
  z: 0.15           # the line's height, m
  y_from: -0.15     # loc00 is the leftmost location
  y_to: 0.15        # loc19 is the rightmost location
  spacing: ends     # how the locations divide the line: ends (loc00 at y_from, loc19 at y_to) | cells (count
                    # equal cells from y_from to y_to, a location at each cell's centre) [4]

# The iCub Cartesian solver's problem [5a, 5c]: position exact, elbow low, rest posture.
solver:
  elbow_weight: 0.01      # 2nd task: pull the elbow (DH frame 6 origin) down to z = elbow_target_z
  elbow_target_z: -1.0    # m: the height the elbow is pulled towards (far below: as low as it goes)
  rest_weight: 0.01       # 3rd task weight
  # rest posture term per controlled joint: torso pulled to rest_torso (deg) with weight 1; arm joints
  # pulled to their current (starting) angle with weight 1, as iCub_SIM's rest_weights (1 1 1 0 ...).
  rest_torso: {torso_pitch: 0.0, torso_yaw: 0.0}
  shoulder_constraints: true   # keep the shoulder within iKin's coupled limits of its three joints (and max_abduction)
  max_abduction: 100.0    # shoulder roll at most this, degrees
  start: base             # where each solve starts: base (the base posture, the arm reset there before each
                          # pointing) | previous (one after the other, loc00 to loc19, each from the posture the
                          # previous pointing left the arm in, read back) [7]
  guess: null             # the optimiser's first posture (degrees, controlled joints): null = the base posture
                          # (iKin starts there); a variant whose base SLSQP cannot leave names one (conf/robot_variants.yaml)

# PyBullet: the arm is moved to the solved posture under position control, then read back.
simulation:
  trajectory_time: 2.0    # s, minimum-jerk path from the base posture (CARTCTRL_DEFAULT_TRAJTIME) [5d]
  settle_time: 1.0        # s held at the goal before the joints are read back
  max_force: 50.0         # N m per joint motor
  position_gain: 0.1      # PyBullet's position-control gain per joint motor
  gravity: -9.81          # m/s^2 along the root z axis

pca_components: 3   # principal components of the 6 controlled joints' angles kept as the gesture
pca_scaling: centred      # the angles the PCA sees: centred (mean-centred, in radians) | standardised (each joint
                          # also divided by its SD over the fitted postures) [7]
pca_fit: postures         # the rows the PCA is fitted on: postures (the 21: 20 pointings and the base) | targets
                          # (the 20 pointings; the base projected on their components) [7]
record: simulated         # the postures stored: simulated (the joints read back from the simulated arm) | solver
                          # (the solver's solution, the posture the controller was sent) [5d]

# The picture of the robot pointing (offscreen TinyRenderer), like the paper's Figure 1.
picture:
  target: 9               # which location the arm points at in the picture
  width: 640              # px: the picture's width
  height: 480             # px: the picture's height

# The eyes, for the camera visual input (visual.source=camera): iKin's iCubEye, kinematic version 1
# (robotology/icub-main src/libraries/iKin/src/iKinFwd.cpp @ 718cf1cb, iCubEye::allocate, types
# "right"/"left"): standard DH rows from the root frame (H0 as the arm's): a, d [m], alpha [rad],
# offset [deg]; limits [deg]. The last frame is the camera's: z the optical axis, x to the image's right,
# y down. iKin blocks the torso links of this chain at 0 (blockLink 0..2): the torso stays straight.
eye:
  dh:
    torso_pitch: [0.032,    0.0,     1.5707963267948966,   0.0]
    torso_roll:  [0.0,     -0.0055,  1.5707963267948966, -90.0]
    torso_yaw:   [0.00231, -0.1933, -1.5707963267948966, -90.0]
    neck_pitch:  [0.033,    0.0,     1.5707963267948966,  90.0]
    neck_roll:   [0.0,      0.001,  -1.5707963267948966, -90.0]
    neck_yaw:    [-0.054,   0.0825, -1.5707963267948966,  90.0]
    eyes_tilt:   [0.0,      0.034,  -1.5707963267948966,   0.0]   # d = +0.034 right eye, -0.034 left
    eye_pan:     [0.0,      0.0,     1.5707963267948966, -90.0]
  limits:
    neck_pitch: [-40.0, 30.0]
    neck_roll: [-70.0, 60.0]
    neck_yaw: [-55.0, 55.0]
    eyes_tilt: [-35.0, 15.0]
    eye_pan: [-50.0, 50.0]
