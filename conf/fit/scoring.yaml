# The scoring choices of the catalogue alone (docs/fit.md): a search over them scores the stored networks
# again and trains nothing once the paper's networks are in the store.
name: scoring
dimensions:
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
