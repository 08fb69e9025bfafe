# Stage 1A: recite the number words. Trigger -> 20 hidden -> numbers, on the two fixed sequences
# (trigger off: silence; trigger on: words 1..10 then silence), 7000 epochs, lr 0.01 (docs/model.md#study-2-tables-ii-and-iii).
name: 1A
description: "recite: T -> N"
inputs: [trigger]
outputs: [numbers]
loop: false
data: recitation    # recitation (the two fixed sequences) | sub_epochs (counting sub-epochs)
hidden: 20
lr: 0.01
length: 7000        # Adam steps (epochs of the two sequences)
