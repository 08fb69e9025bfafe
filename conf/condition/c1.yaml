# Study 1, condition 1: V -> N
description: "V -> N"
inputs: [trigger, visual]
outputs: [numbers]
loop: false
