# method §7, the paper: test the weights of the last epoch (no checkpoint callback needed).
