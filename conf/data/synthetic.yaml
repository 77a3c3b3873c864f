# The embedded synthetic corpus (method §11), generated on first use and cached under outputs/cache.
_target_: addressee.data.datamodule.AddresseeDataModule
name: synthetic  # logged as the `data` param
source: synthetic
path: null  # cache directory; null = outputs/cache
synthetic:
  seed: 0  # the corpus's own seed: training seeds do not change the data
  scale: 1.0  # 1.0 ≈ the paper's corpus (≈1,800 sequences after flipping); 0.05 for tests
  n_slots: 10
flip:
  swap_keypoints: true  # method §5 project default; false = the reference's flip
labeling: ${head.name}  # three_class | binary (method §1), set by the head
fold: ${fold}
seed: ${seed}
val_per_class: 30  # method §7
batch_size: 10  # sequences (= 100 frames)
num_workers: 0
