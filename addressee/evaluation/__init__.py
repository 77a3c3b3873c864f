"""Scoring test predictions (SPEC §8): sequence, utterance vote, first sequence, time buckets."""
