# Stage 1B: point at the objects. Condition 2 (V -> G), 68 hidden, lr 0.02, as many sub-epochs as
# Stage 2, with the study's gesture padding (docs/model.md#study-2-tables-ii-and-iii).
name: 1B
description: "point: V -> G"
inputs: [trigger, visual]
outputs: [gestures]
loop: false
data: sub_epochs
hidden: 68
lr: 0.02
length: ${train.sub_epochs}
