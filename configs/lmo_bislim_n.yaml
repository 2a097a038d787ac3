# BiSlim-6D nano for the 8 Occluded-LINEMOD objects: the base of the shipped model,
# whose runs C and D fine-tune at input_size [384, 512] and [480, 640] via --set
# (models/README.md).
# Data: renders from `bislim6d synth` (see models/README.md) plus the 50 real
# LM-O train-split images; validation on the real val split (never trained on).
name: lmo_bislim_n
network: bislim
size: n
input_size: [320, 416]      # (H, W): 640x480 images letterboxed at scale 0.65
class_names: [ape, can, cat, driller, duck, eggbox, glue, holepuncher]
obj_ids: [1, 5, 6, 8, 9, 10, 11, 12]
data:
  train:
    - {root: ../../data_synth/lmo_pbr, weight: 0.4}
    - {root: ../../shared/data/lmo, split: test, split_file: ../../shared/data/lmo/splits/train.txt, weight: 0.6}
  val: {root: ../../shared/data/lmo, split: test, split_file: ../../shared/data/lmo/splits/val.txt}
  occluders: ../../shared/data/backgrounds
  min_visib: 0.1
augment:
  rotation_deg: 15
  scale: [0.75, 1.35]
  shift: 0.15
loss:
  kind: ploss
schedule:
  epochs: 27
  epoch_size: 1024
  batch_size: 8
  optimizer: adamw
  lr: 0.002
  warmup_epochs: 3
  ema_decay: 0.999
  workers: 1
  threads: 1                # one core: robust when the machine is shared (see models/README.md)
  val_every: 5
out: runs/train
