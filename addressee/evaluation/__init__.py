"""Evaluation: the metric keys (`keys`), the utterance vote (`vote`, NumPy), the method §8 scores from a
predictions table (`metrics`) and the test-time callback that writes and logs them (`callback`)."""
