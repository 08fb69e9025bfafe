"""The iCub arm in PyBullet and the gesture table it produces (docs/model.md#the-gesture-signal-and-the-robot)."""
