# No logger: scores, predictions.csv and the config are still written to the run folder.
