# Ablation baseline (issue 18): BiSlim-6D nano with CSPDarknet from scratch, the
# "float" renders (objects over photos, bislim6d synth --scene float) and the 50 real
# LM-O train_blocks images; validation on the real val_blocks images, whole blocks of
# the sequence apart from the training ones. Every ablation row trains with the same
# budget: 1 thread, batch 8, 320x320 windows of the 640x480 input, the same epochs.
name: lmo_scratch_float
network: bislim
size: n
backbone: cspdarknet
input_size: [480, 640]      # (H, W): 640x480 images at scale 1
crop_size: [320, 320]       # training windows at that scale, around a random object
class_names: [ape, can, cat, driller, duck, eggbox, glue, holepuncher]
obj_ids: [1, 5, 6, 8, 9, 10, 11, 12]
data:
  train:
    - {root: ../../../data_synth/lmo_pbr, weight: 0.5}
    - {root: ../../../shared/data/lmo, split: test, split_file: ../../../shared/data/lmo/splits/train_blocks.txt, weight: 0.5}
  val: {root: ../../../shared/data/lmo, split: test, split_file: ../../../shared/data/lmo/splits/val_blocks.txt}
  occluders: ../../../shared/data/backgrounds
  min_visib: 0.1
augment:
  rotation_deg: 15
  tilt_deg: 8
  scale: [0.75, 1.35]
  shift: 0.15
loss:
  kind: ploss
schedule:
  epochs: 12
  epoch_size: 512
  batch_size: 8
  optimizer: adamw
  lr: 0.002
  warmup_epochs: 1
  ema_decay: 0.999
  workers: 1
  threads: 1
  val_every: 4
out: runs/train
