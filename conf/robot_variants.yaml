# The robot choices the paper's text leaves open (docs/robot.md#7-what-the-paper-does-not-pin-down), each a
# set of values that replace keys of conf/robot/icub.yaml. The first value of each is the shipped robot
# (countgrid/robot/postures.csv). A run picks a combination with gestures.robot.<choice>=<value>. Shipped in
# countgrid/robot/tables/ (written by `python -m countgrid.robot.tables`; one of them: `python -m countgrid.robot
# variant.<choice>=<value> ...`): every combination of base, line_height, line_centre and record, and each later
# choice's values alone; any other combination is generated on its first use and cached (docs/robot.md, section 7).
base:
  # "the arm base position (where the iCub arm is down aside its body)"; Study 2: "the iCub 'home
  # position' for the robot simulator" [3]
  home: {}
  # the arm hanging straight down, every joint at 0 (elbow 0 lies below the simulator's 15.5 limit: the
  # posture iKin's model has, not one the simulated arm can hold). SLSQP cannot leave that singular
  # posture, so the solver's first point is the home posture; where SLSQP does converge from the base,
  # both give the same solution (tests/test_robot.py).
  zero:
    base: {shoulder_pitch: 0.0, shoulder_roll: 0.0, shoulder_yaw: 0.0, elbow: 0.0}
    solver: {guess: {shoulder_pitch: -25.0, shoulder_roll: 20.0, shoulder_yaw: 0.0, elbow: 50.0}}
  # the arm hanging as far as the simulator lets it: every reference 0, the elbow clamped to its
  # 15.5-degree limit (iCub_SIM before homing) [3]
  elbow_limit:
    base: {shoulder_pitch: 0.0, shoulder_roll: 0.0, shoulder_yaw: 0.0, elbow: 15.5}
    solver: {guess: {shoulder_pitch: -25.0, shoulder_roll: 20.0, shoulder_yaw: 0.0, elbow: 50.0}}
line_height:
  # "15 cm above its hip": above the root frame's origin, at waist level, as iCub users say [4]
  root: {}
  # above the leg's hip joints, 0.1199 m below the root: z = 0.15 - 0.1199 [4]
  hip_joints:
    targets: {z: 0.0301}
line_centre:
  # "30 cm in front of it. The length of the line was 30 cm": centred on the body's midline [4]
  midline: {}
  # centred in front of the right shoulder (y = +0.110 m), the arm that points [4]
  shoulder:
    targets: {y_from: -0.04, y_to: 0.26}
record:
  # "The joint angles were stored": read back from the simulated arm after its motion (the encoders) [5d]
  simulated: {}
  # the solver's solution, the posture the controller was sent (getDesired), without the motion's shortfall [5d]
  solver:
    record: solver
line_front:
  # "30 cm in front of it", measured from the root frame's origin (x = -0.30), which lies inside the
  # robot on the torso-pitch axis [1, 4]
  root: {}
  # from the front of the waist: iCub_SIM's waist box is 0.064 m deep, centred on the root (the
  # torso-pitch cylinder's radius is 0.031 m), so its front is 0.032 m ahead of the root: x = -0.332 [7]
  waist:
    targets: {x: -0.332}
  # from the front of the chest, the body at the line's height (z = 0.15 m): iCub_SIM's chest boxes are
  # 0.109 m deep, centred 0.0055 m ahead of the root, so their front is 0.060 m ahead: x = -0.360 [7]
  chest:
    targets: {x: -0.36}
line_spacing:
  # "uniformly distributed in a line ... The length of the line was 30 cm": loc00 and loc19 at the
  # line's ends, 30/19 = 1.58 cm apart [4]
  ends: {}
  # 20 equal cells of 1.5 cm, a location at each cell's centre (loc00 at 0.75 cm from the end), as a
  # 20-unit visual map divides its field [7]
  cells:
    targets: {spacing: cells}
pointing_order:
  # every pointing solved from the base posture, the arm reset there before each [5a, 7]
  from_base: {}
  # "The robot was made to point to 20 locations": one after the other, loc00 to loc19 (the text's order,
  # "from left to right"), each solved from the posture the previous pointing left the arm in [5a, 7]
  left_to_right:
    solver: {start: previous}
pca_scaling:
  # "The Principle Component Analysis has been applied on the data": mean-centred, in radians (as
  # scikit-learn's PCA) [7]
  centred: {}
  # each joint also divided by its SD over the fitted postures (StandardScaler before the PCA) [7]
  standardised:
    pca_scaling: standardised
pca_fit:
  # fitted on the 21 postures: the 20 pointings and "Additionally, the arm base position ... was also
  # included" [7]
  postures: {}
  # fitted on the 20 pointings; the base posture projected on their components [7]
  targets:
    pca_fit: targets
