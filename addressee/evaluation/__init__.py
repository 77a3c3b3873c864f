"""Evaluation: the metric keys (`keys`), the utterance vote (`vote`, NumPy), the SPEC §8 scores from a
predictions table (`metrics`) and the test-time callback that writes and logs them (`callback`)."""
