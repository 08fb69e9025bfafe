# Study 1, condition 4: V (+ G from the loop) -> N, G
description: "V (+ G from the loop) -> N, G"
inputs: [trigger, visual]
outputs: [numbers, gestures]
loop: true
