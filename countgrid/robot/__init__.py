"""The iCub arm in PyBullet and the gesture table it produces (SPEC section 5)."""
