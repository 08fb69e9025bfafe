# Study 1, condition 8: V, G -> N, G
description: "V, G -> N, G"
inputs: [trigger, visual, gesture]
outputs: [numbers, gestures]
loop: false
