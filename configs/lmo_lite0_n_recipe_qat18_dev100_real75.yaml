# The dev100 twin of configs/ablation/lmo_lite0_n_recipe_qat18_plus_val135_real75.yaml
# (issue 18, 2026-12-23 night): the same stage from the recipe's file with the renders at
# weight 0.25 and all 100 dev frames at 0.75 (train_blocks and val_blocks 0.375 each).
# Runs only if that proxy passes its rule; then its pair replaces the shipped dev100 files
# unscored (it trains on val_blocks). Exported as the shipped pair (--int8 --calib
# TRAIN_BLOCKS_DIR --calib-count 50), threshold 0.45 (bislim6d threshold FILE 0.45).
# Run: bislim6d train configs/lmo_lite0_n_recipe_qat18_dev100_real75.yaml --no-val
#   --out runs/train/lmo_lite0_n_recipe_qat18_dev100_real75
name: lmo_lite0_n_recipe_qat18_dev100_real75
network: bislim
size: n
backbone: efficientnet-lite0
input_size: [480, 640]      # (H, W): 640x480 images at scale 1
crop_size: [320, 320]       # training windows at that scale, around a random object
class_names: [ape, can, cat, driller, duck, eggbox, glue, holepuncher]
obj_ids: [1, 5, 6, 8, 9, 10, 11, 12]
data:
  train:
    - {root: ../../data_synth/lmo_table, weight: 0.25}
    - {root: ../../shared/data/lmo, split: test, split_file: ../../shared/data/lmo/splits/train_blocks.txt, weight: 0.375}
    - {root: ../../shared/data/lmo, split: test, split_file: ../../shared/data/lmo/splits/val_blocks.txt, weight: 0.375}
  val: {root: ../../shared/data/lmo, split: test, split_file: ../../shared/data/lmo/splits/val_blocks.txt}
  occluders: ../../shared/data/backgrounds
  min_visib: 0.1
augment:
  rotation_deg: 15
  tilt_deg: 8
  scale: [0.75, 1.35]
  shift: 0.15
loss:
  kind: ploss
schedule:
  epochs: 18
  epoch_size: 512
  batch_size: 8
  optimizer: adamw
  lr: 0.0001
  freeze_blocks: 6
  warmup_epochs: 0.5
  ema_decay: 0.999
  workers: 1
  threads: 1
  val_every: 4
  quantization_aware: true
out: runs/train
init: ../runs/init/bislim6d_lmo_lite0_b2aa8cf.onnx
direct_pose: true
