# Ablation row (issue 21): configs/ablation/lmo_scratch_table.yaml with every SiLU
# replaced by ReLU (the activation onnxruntime folds into a quantised conv), everything
# else equal. The pair measures what ReLU costs in accuracy, fp32 and INT8, next to its
# INT8 speed (benchmarks/results/backends.md).
name: lmo_scratch_table_relu
network: bislim
size: n
backbone: cspdarknet
input_size: [480, 640]      # (H, W): 640x480 images at scale 1
crop_size: [320, 320]       # training windows at that scale, around a random object
class_names: [ape, can, cat, driller, duck, eggbox, glue, holepuncher]
obj_ids: [1, 5, 6, 8, 9, 10, 11, 12]
data:
  train:
    - {root: ../../../data_synth/lmo_table, weight: 0.5}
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
  epochs: 32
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
activation: relu
