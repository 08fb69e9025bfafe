# The catalogue: every open choice of the paper argued from its words (docs/fit.md), scoring and training.
name: catalogue
dimensions:
  - key: scoring.gesture_window
    kind: scoring
    studies: [1, 2]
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
