# "Go to base": after the last object, and for trigger-off sequences, the gesture is the base (home) posture.
name: base   # the padding's name (stay | base), as reports and results.csv give it
