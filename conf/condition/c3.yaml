# Study 1, condition 3: V -> N, G
description: "V -> N, G"
inputs: [trigger, visual]
outputs: [numbers, gestures]
loop: false
