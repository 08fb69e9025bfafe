# @package _global_
# debug=smoke: a run of seconds that checks a config, a condition of one's own or the install end to
# end; its numbers are not results (2 repetitions of 300 sub-epochs, 2 test sets, nothing stored).
# Keys given on the command line still win, e.g. debug=smoke store=outputs/smoke.sqlite.
repetitions: 2
test_sets: 2
train:
  sub_epochs: 300
store: null
