# Study 1, condition 6: G -> N, G
description: "G -> N, G"
inputs: [trigger, gesture]
outputs: [numbers, gestures]
loop: false
