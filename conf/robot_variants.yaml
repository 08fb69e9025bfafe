# The robot choices the paper's text leaves open (docs/robot.md#7-what-the-paper-does-not-pin-down), each a
# set of values that replace keys of conf/robot/icub.yaml. The first value of each is the shipped robot
# (countgrid/robot/postures.csv). A run picks a combination with gestures.robot.<choice>=<value>; every
# other combination's table is shipped in countgrid/robot/tables/, written by `python -m countgrid.robot.tables`
# (one of them: `python -m countgrid.robot variant.<choice>=<value> ...`).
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
