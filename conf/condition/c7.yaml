# Study 1, condition 7: V, G -> N
description: "V, G -> N"
inputs: [trigger, visual, gesture]
outputs: [numbers]
loop: false
