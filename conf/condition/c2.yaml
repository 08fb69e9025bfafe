# Study 1, condition 2: V -> G
description: "V -> G"
inputs: [trigger, visual]
outputs: [gestures]
loop: false
