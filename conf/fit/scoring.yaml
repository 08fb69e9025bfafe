# The scoring choices of the catalogue alone (docs/fit.md): a search over them rescores stored networks
# and trains nothing once the paper's networks are in the store.
name: scoring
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
