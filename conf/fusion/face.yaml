# Exp. 1.c: face only
name: face
params:
  hidden: 512
  out: 128
