# English number words one..ten as phonological feature vectors, for numbers.encoding=phonetic
# (numbers.words=english). Another language is another file like this one: numbers.words=NAME finds
# conf/words/NAME.yaml, or give the path of a file of your own. countgrid/model/words.py reads it.
#
# Pronunciations: the CMU Pronouncing Dictionary (cmudict 0.7b, Carnegie Mellon University), ARPAbet
# symbols with stress digits (1: primary stress). The phoneme inventory is the ARPAbet of that dictionary
# (39 phonemes); only the 17 that one..ten use are listed below, each with its IPA equivalent.
# Features: PanPhon (Mortensen et al. 2016, "PanPhon: A Resource for Mapping IPA Segments to Articulatory
# Feature Vectors", COLING 2016), file panphon/data/ipa_bases.csv: for each IPA segment, the features it
# has as '+' ('-' and '0' are both absent here). A diphthong is its two segments.
#
# A word's vector (words.py): three slots, onset (the consonants before the primary-stressed vowel),
# nucleus (that vowel) and coda (the consonants after it; an unstressed vowel, as in seven, is left out).
# Each slot carries the features listed for it below, 1 where any of the slot's segments has the feature
# '+', 0 otherwise (an empty slot is all 0; silence, the target when no word is due, is all 0 too).
name: english
words:          # in counting order, one word per number 1..10
  one: W AH1 N
  two: T UW1
  three: TH R IY1
  four: F AO1 R
  five: F AY1 V
  six: S IH1 K S
  seven: S EH1 V AH0 N
  eight: EY1 T
  nine: N AY1 N
  ten: T EH1 N
phonemes:       # ARPAbet -> IPA (the usual correspondence, General American)
  W: w
  N: n
  T: t
  TH: θ
  R: ɹ
  F: f
  V: v
  S: s
  K: k
  AH: ʌ         # AH0, unstressed, is ə
  UW: u
  IY: i
  AO: ɔ
  AY: aɪ
  IH: ɪ
  EH: ɛ
  EY: eɪ
unstressed:     # ARPAbet vowels whose unstressed form (digit 0) is another segment
  AH: ə
segments:       # PanPhon's '+' features of each IPA segment used
  w: [son, cont, voi, lab, hi, back, round]
  n: [son, cons, nas, voi, ant, cor]
  t: [cons, ant, cor]
  θ: [cons, cont, ant, cor, distr]
  ɹ: [son, cont, voi, ant, cor, hi, back, round]
  f: [cons, cont, strid, ant, lab]
  v: [cons, cont, strid, voi, ant, lab]
  s: [cons, cont, strid, ant, cor]
  k: [cons, hi, back]
  ʌ: [syl, son, cont, voi, back, tense]
  ə: [syl, son, cont, voi, back]
  u: [syl, son, cont, voi, lab, hi, back, round, tense]
  i: [syl, son, cont, voi, hi, tense]
  ɔ: [syl, son, cont, voi, back, round]
  a: [syl, son, cont, voi, lo, back, tense]
  ɪ: [syl, son, cont, voi, hi]
  ɛ: [syl, son, cont, voi]
  e: [syl, son, cont, voi, tense]
slots:          # the features each slot carries (29 output units in all)
  onset: [son, cont, nas, strid, voi, ant, cor, distr, lab, hi, back, round]
  nucleus: [hi, lo, back, round, tense]
  coda: [son, cont, nas, strid, voi, ant, cor, distr, lab, hi, back, round]
