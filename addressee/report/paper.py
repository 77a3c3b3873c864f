"""The paper's own numbers (method §9: Vernissage, 10-fold, percentages), printed beside ours."""

from __future__ import annotations

#: Table II: weighted F1 (mean, std) per level, by fusion (Exp. 1, 3-class).
TABLE2 = {
    "intermediate": {"sequence": (75.01, 8.60), "utterance": (76.48, 8.42), "first": (74.15, 9.19)},
    "late": {"sequence": (73.18, 7.57), "utterance": (74.19, 7.97), "first": (71.88, 5.03)},
    "face": {"sequence": (72.83, 5.86), "utterance": (73.22, 6.93), "first": (72.07, 8.89)},
    "pose": {"sequence": (72.60, 6.75), "utterance": (71.05, 7.76), "first": (70.77, 8.84)},
}

#: Table III: per class (sequences) recall / precision / F1, by fusion.
TABLE3 = {
    "intermediate": {"LEFT": (80.72, 79.07, 78.61), "ROBOT": (70.09, 72.05, 67.52), "RIGHT": (81.76, 84.34, 81.75)},
    "late": {"LEFT": (83.34, 77.28, 79.38), "ROBOT": (54.91, 72.63, 59.51), "RIGHT": (89.22, 75.43, 80.78)},
    "face": {"LEFT": (78.43, 77.58, 77.46), "ROBOT": (62.83, 68.59, 61.21), "RIGHT": (80.73, 78.11, 78.13)},
    "pose": {"LEFT": (71.99, 76.84, 72.95), "ROBOT": (75.16, 65.37, 68.56), "RIGHT": (67.11, 73.19, 68.87)},
}

#: Incremental weighted F1 at 0.8 / 1.6 / 2.4 / over 2.4 s, by fusion.
INCREMENTAL = {
    "intermediate": (74.15, 76.48, 76.5, 79.8),
    "late": (71.88, 72.03, 75.22, 77.22),
    "face": (72.07, 75.04, 77.26, 78.25),
    "pose": (70.77, 70.23, 70.44, 70.49),
}

#: Exp. 2 (binary head, intermediate fusion), as printed: the ADDRESSED class's scores and the overall
#: weighted F1 per level. The paper's "sensitivity" (80.7) differs from its recall (73.78); method §8 takes
#: recall = sensitivity, so the report shows specificity beside it instead.
EXP2 = {
    "recall": 73.78,
    "precision": 74.23,
    "f1": 72.73,
    "sensitivity": 80.7,
    "sequence": 77.36,
    "utterance": 79.7,
    "first": 79.97,
}
