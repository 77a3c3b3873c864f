# Exp. 1.d: pose only (hidden 256 as the paper's Table I; the reference's CLI says 512, method §12)
name: pose
params:
  hidden: 256
  out: 128
