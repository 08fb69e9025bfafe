# The catalogue (docs/fit.md): every open choice of the paper as a config key of `python -m countgrid`,
# its candidates each argued from the paper's words (quoted, with the section), the spec reading's value
# (`spec`, today's default) among them. kind: scoring (stored networks scored again) | training (networks
# trained); studies: the studies a key can change. Considered and not a key: the iCub tutorial's torso-pitch
# cap (it never binds: the solutions' torso pitch lies within [-10, +10.3] degrees on every table),
# scoring.word_threshold (no other value argued by the text), a sequential solve from right to left (the text
# gives the locations "from left to right"). The gestures.robot.* keys are the robot's tables
# (conf/robot_variants.yaml, docs/robot.md#7-what-the-paper-does-not-pin-down).
name: catalogue    # the space's name: its Optuna journal is outputs/optuna/fit-catalogue.journal
dimensions:        # the open choices: key, kind (scoring | training), studies it changes, spec value, candidates
- key: scoring.gesture_window
  kind: scoring
  studies:
  - 1
  - 2
  spec: n_plus_1
  candidates:
  - value: n_plus_1
    section: Evaluation
    argument: '"we will only consider n+1 first elements of the sequence, where n is the number of counted objects", under both paddings'
  - value: pointing
    section: Evaluation
    argument: '"as they are repetition of the last element": the reason holds under stay; under base the (n+1)-th target is home, not a pointing'
  - value: all
    section: Evaluation
    argument: 'against: "we will only consider n+1 first elements" excludes the padding steps; kept to show what scoring them does'
- key: scoring.word_rule
  kind: scoring
  studies:
  - 1
  - 2
  spec: most_active
  candidates:
  - value: most_active
    section: Model outputs
    argument: '"the one-hot coding has been used. This type of coding helps to calculate the percent accuracy of the network": the word is the code''s one active unit, read as the most active unit over 0.5'
  - value: every_unit
    section: Model outputs
    argument: '"one-hot coding": the whole code must be reproduced, the word''s unit above 0.5 and every other below; a second unit above 0.5 is not "a correct sequence of number words"'
- key: scoring.gesture_tolerance
  kind: scoring
  studies:
  - 1
  - 2
  spec: null
  candidates:
  - value: null
    section: Evaluation of the results
    argument: '"the pointing was performed correctly to 3 of them": a pointing is correct when it is nearer its target''s gesture than any other gesture, the nearest prototype'
  - value: 0.5
    section: Evaluation of the results
    argument: '"the pointing was performed correctly to 3 of them": correct means at the target, read as within half the way to the nearest other gesture, not merely nearer to it than to the 21 others (the gestures are "real numbers", footnote of Gestures results)'
  - value: 1.0
    section: Evaluation of the results
    argument: 'against: within the whole distance to the nearest other gesture accepts an output lying on a neighbour''s gesture, which is not "performed correctly" to the target'
- key: scoring.gesture_prototypes
  kind: scoring
  studies:
  - 1
  - 2
  spec: all
  candidates:
  - value: all
    section: Model outputs
    argument: '"Additionally, the arm base position ... was also included": the table''s 21 postures and the zero padding are all gestures the network can make, so an output is read among all 22'
  - value: targets
    section: Model Training (Study 1)
    argument: '"when a zero value or base position is set in the remaining elements": the zero gesture is a padding value, never due in the n+1 steps scored (nor the base under stay); "pointing was performed correctly" is judged among the gestures the sequence asks for'
- key: scoring.empty_set
  kind: scoring
  studies:
  - 1
  - 2
  spec: false
  candidates:
  - value: false
    section: Results (Study 1), Table I
    argument: '"% of correct counting responses for 1 to 10 items" (Table I, note b; Table II, note a: "% of correct responses for 1 to 10 items"): n = 0 is not among the scored responses'
  - value: true
    section: Counting task
    argument: '"The model was trained and tested for number of objects ranging from 0 to 10": the trigger-on empty set, where the network must stay silent, is among the tested responses'
- key: scoring.trigger_off
  kind: scoring
  studies:
  - 1
  - 2
  spec: false
  candidates:
  - value: false
    section: Results (Study 1), Table I
    argument: '"% of correct counting responses for 1 to 10 items": a trigger-off sequence is no counting response for any number of items'
  - value: true
    section: Model inputs
    argument: '"The network is supposed to produce zeros at the output whenever the trigger unit is off": half of every test sub-epoch ("with an alternating trigger") tests that, and "tested with 50 different test sets" does not leave it out'
- key: pretrained_lr.recite
  kind: training
  studies:
  - 2
  spec: stage2
  candidates:
  - value: stage2
    section: Study 2, Stage 2
    argument: '"the learning rate was again chosen ... and set to 0.001": one rate for every pre-trained Stage 2 cell'
  - value: no_pretraining
    section: Conclusions
    argument: '"the learning rate values were chosen using hyper parameter search for each stage of the training": a 1A-only network has 68 of its 88 hidden units untrained, like the No cells, which "run in exactly the same manner as Study 1" at 0.005'
- key: train.loss
  kind: training
  studies:
  - 1
  - 2
  spec: sum
  candidates:
  - value: sum
    section: Study 2, Gestures results (footnote)
    argument: '"The training loss function is calculated as a sum squared error": the squared errors summed over units, steps and sequences, the number and gesture blocks unweighted'
  - value: mean
    section: Model description
    argument: '"The environment that was used for creating the network is the Tensorflow library": Keras in TensorFlow, compile(loss="mse") with two outputs, takes each output''s mean over its units, steps and sequences and adds the two, which a user may still call a "sum squared error"; against it, the footnote names the sum in so many words'
- key: train.adam_eps
  kind: training
  studies:
  - 1
  - 2
  spec: 1.0e-08
  candidates:
  - value: 1.0e-08
    section: Model description; Study 1, Model Training
    argument: '"the Tensorflow library" and "The Adam optimizer was used for the training": tf.train.AdamOptimizer''s default epsilon, 1e-8; the text names no other'
  - value: 1.0e-07
    section: Model description; Study 1, Model Training
    argument: '"the Tensorflow library" and "The Adam optimizer was used": Keras'' Adam (keras.optimizers.Adam, tf.keras'' too) defaults to 1e-7, if the network was a Keras model in TensorFlow'
- key: train.adam_eps_form
  kind: training
  studies:
  - 1
  - 2
  spec: algorithm_1
  candidates:
  - value: algorithm_1
    section: Study 1, Model Training
    argument: '"The Adam optimizer was used for the training": Adam as its paper''s Algorithm 1 states it, eps added to the root of the bias-corrected second moment (torch''s Adam)'
  - value: epsilon_hat
    section: Model description
    argument: '"The environment that was used for creating the network is the Tensorflow library": TensorFlow''s and Keras'' Adam add eps to the uncorrected root ("epsilon hat", the formula before Kingma and Ba''s section 2.1), a larger eps early in training; it matters most with train.loss=mean''s small gradients'
- key: model.recurrent_init
  kind: training
  studies:
  - 1
  - 2
  spec: glorot_uniform
  candidates:
  - value: glorot_uniform
    section: Study 1, Model Training; Study 2, Stage 2
    argument: '"The weights were initialized using Glorot uniform initializer and biases were initialized with zero values": every weight matrix, the context weights too'
  - value: orthogonal
    section: Study 1, Model Training; Model description
    argument: '"The weights were initialized using Glorot uniform initializer and biases were initialized with zero values", in "the Tensorflow library": these are exactly a Keras layer''s kernel_initializer and bias_initializer defaults, and a Keras recurrent layer''s third default, recurrent_initializer, is orthogonal: the text may report the defaults of the kernels and biases it names'
- key: model.loop_start
  kind: training
  studies:
  - 2
  spec: pad
  candidates:
  - value: pad
    section: Study 2, Model Training
    argument: '"When the trigger was equal to zero, the input gestures were set to the base position signal throughout all time steps": before the first pointing the gesture is the trigger-off one, zero under stay, the base under base'
  - value: zero
    section: 'Study 1, Input: Visual (and Gestures from a loop)'
    argument: '"At the next step (next object), such proprioceptive gesture signal from the previous pointing is used as an input": at the first step there is no previous pointing, and a loop never fed holds zero (the same as pad under stay, so Study 1 is unchanged)'
- key: model.loop_gradient
  kind: training
  studies:
  - 1
  - 2
  spec: through
  candidates:
  - value: through
    section: Study 1, Model Training; Study 2, Model Training
    argument: '"The training uses supervised learning by backpropagation through time": the gradient runs back through every recurrent path, the output-input loop too'
  - value: stopped
    section: Model Architecture
    argument: '"Jordan recurrent loop where the network copies the output block" and "The blocks: Gestures^-1 and Context are not considered as model inputs as they are part of the recurrent loops": a copied output fed back as an input, as Jordan''s networks were trained, carries no gradient to the step that produced it'
- key: study.stage2.stage_networks
  kind: training
  studies:
  - 2
  spec: shared
  candidates:
  - value: shared
    section: Study 2, Model Training
    argument: '"These two stages could be run in parallel as they use different weights" and "this training was conducted for two configurations with the output-input loop and without it": the pre-training is described once, then used by both configurations'
  - value: per_loop
    section: Study 2, Results
    argument: '"For all four pre-training options ... the difference between training with the loop or without it was statistically not significant": with own stage networks each loop variant is an independent sample (repetition k of L and NL are paired under shared), which such a test assumes; the text never says the pre-trainings were reused'
- key: model.loop_feed
  kind: training
  studies:
  - 1
  - 2
  spec: output
  candidates:
  - value: output
    section: 'Study 1, Input: Gestures from a loop'
    argument: '"such proprioceptive gesture signal from the previous pointing is used as an input": the network''s own gesture output of the step before, a closed loop'
  - value: target
    section: Model Architecture
    argument: '"Jordan recurrent loop where the network copies the output block": in training a copied output may be the teacher''s target (teacher forcing, as Jordan networks were often trained); against it, "from the previous pointing" names the pointing made'
- key: gestures.robot.base
  kind: training
  studies:
  - 1
  - 2
  spec: home
  candidates:
  - value: home
    section: Experimental Conditions (Study 2)
    argument: '"The base position was obtained when the robot arm was directed down the robot body (the iCub ''home position'' for the robot simulator)": iCub_SIM''s start-up home, arm (-25, 20, 0, 50) degrees'
  - value: zero
    section: Model outputs
    argument: '"the arm base position (where the iCub arm is down aside its body)": the arm hanging straight, every joint at 0 (below the simulator''s 15.5-degree elbow limit: iKin''s model, not the simulated arm; against it, Study 2 names the simulator''s home)'
  - value: elbow_limit
    section: Model outputs
    argument: '"where the iCub arm is down aside its body": hanging as far as the simulator allows, every reference 0 and the elbow at its 15.5-degree limit (iCub_SIM before homing)'
- key: gestures.robot.line_height
  kind: training
  studies:
  - 1
  - 2
  spec: root
  candidates:
  - value: root
    section: Model outputs
    argument: '"a line placed 15 cm above its hip": the hip as iCub users say it, the root frame at the waist on the torso-pitch axis, z = 0.15 m'
  - value: hip_joints
    section: Model outputs
    argument: '"15 cm above its hip": the legs'' hip joints, 0.1199 m below the root, so z = 0.030 m'
- key: gestures.robot.line_centre
  kind: training
  studies:
  - 1
  - 2
  spec: midline
  candidates:
  - value: midline
    section: Model outputs
    argument: '"20 locations in front of it ... 30 cm in front of it. The length of the line was 30 cm": in front of the robot, centred on its body''s midline'
  - value: shoulder
    section: Model outputs
    argument: '"The right arm Cartesian controller was used to move the arm": a line in front of the pointing arm, centred on the right shoulder (y = 0.11 m); against it, "in front of it" names the robot'
- key: gestures.robot.record
  kind: training
  studies:
  - 1
  - 2
  spec: simulated
  candidates:
  - value: simulated
    section: Model outputs
    argument: '"The right arm Cartesian controller was used to move the arm ... The joint angles were stored": the angles of the arm after it moved, read back from the simulator (the controller stops within 1 cm)'
  - value: solver
    section: Model outputs
    argument: '"The joint angles were stored": the controller''s solution, the posture it was sent to (getDesired), without the motion''s shortfall'
- key: gestures.robot.line_front
  kind: training
  studies:
  - 1
  - 2
  spec: root
  candidates:
  - value: root
    section: Model outputs
    argument: '"a line placed 15 cm above its hip and 30 cm in front of it": 30 cm from the point the height is measured from, the root frame''s origin at the waist (x = -0.30 m), as the iCub''s Cartesian targets are given'
  - value: waist
    section: Model outputs
    argument: '"15 cm above its hip and 30 cm in front of it": "it" is the robot, and a person measures "in front of" a robot from its body''s surface; at the hip, iCub_SIM''s waist is 0.064 m deep about the root, so the line lies 0.332 m in front of the root'
  - value: chest
    section: Model outputs
    argument: '"20 locations in front of it ... 30 cm in front of it": from the body''s front at the line''s own height, 15 cm up, where iCub_SIM''s chest boxes (0.109 m deep, centred 0.0055 m ahead of the root) stand: 0.360 m in front of the root'
- key: gestures.robot.line_spacing
  kind: training
  studies:
  - 1
  - 2
  spec: ends
  candidates:
  - value: ends
    section: Model outputs
    argument: '"These locations were uniformly distributed in a line ... The length of the line was 30 cm": the line runs from the first location to the last, 30/19 = 1.58 cm apart'
  - value: cells
    section: Model outputs; Model inputs (Visual)
    argument: '"uniformly distributed" over "The length of the line was 30 cm", the locations "corresponding to 20 locations in the visual input" of "20 units corresponding to 20 spacial locations": 20 equal cells of 1.5 cm, each location at its cell''s centre, as a 20-unit map divides its field'
- key: gestures.robot.pointing_order
  kind: training
  studies:
  - 1
  - 2
  spec: from_base
  candidates:
  - value: from_base
    section: Model outputs
    argument: '"The robot was made to point to 20 locations in front of it ... The joint angles were stored": each pointing a movement of its own from the arm''s base position, which "was also included" as the posture the arm rests in'
  - value: left_to_right
    section: Model outputs; Model inputs
    argument: '"The robot was made to point to 20 locations" with "The right arm Cartesian controller", which solves from the arm''s current posture: one pointing after the other, in the order the text gives the locations ("from left to right"), each solved from the previous pointing''s posture'
- key: gestures.robot.pca_scaling
  kind: training
  studies:
  - 1
  - 2
  spec: centred
  candidates:
  - value: centred
    section: Model outputs
    argument: '"The Principle Component Analysis has been applied on the data": the angles as stored, mean-centred and unscaled (a PCA''s own preprocessing, scikit-learn''s PCA)'
  - value: standardised
    section: Model outputs
    argument: '"applied on the data ... 3 components carry more than 97% of the total statistical information": each joint''s angle standardised first (the other common preprocessing), so that no joint''s range dominates the "statistical information"'
- key: gestures.robot.pca_fit
  kind: training
  studies:
  - 1
  - 2
  spec: postures
  candidates:
  - value: postures
    section: Model outputs
    argument: '"The joint angles were stored. Additionally, the arm base position ... was also included. The Principle Component Analysis has been applied on the data": the 21 postures, the base among them'
  - value: targets
    section: Model outputs
    argument: '"The robot was made to point to 20 locations ... The joint angles were stored": the PCA fitted on the 20 pointings, "Additionally" read as the base added to the gesture set after, projected on their components'
