# @package _global_
# The 2023 model (method §6): its parts are the fusion and head groups (conf/fusion, conf/head), its
# optimisers conf/optim and its input transform conf/input/paper2023.yaml.
model:
  name: paper2023
