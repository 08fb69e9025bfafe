# Study 1, condition 5: G -> N
description: "G -> N"
inputs: [trigger, gesture]
outputs: [numbers]
loop: false
