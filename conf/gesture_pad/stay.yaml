# "Stay at the last one": after the last object the gesture repeats the last location;
# trigger-off sequences (and n = 0) have zero gestures.
name: stay   # the padding's name (stay | base), as reports and results.csv give it
