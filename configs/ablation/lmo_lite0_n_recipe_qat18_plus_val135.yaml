# Reference for configs/ablation/lmo_lite0_n_recipe_qat18_plus_val135_real75.yaml (issue 18,
# 2026-12-23 night): configs/ablation/lmo_lite0_n_direct_long_qat18_plus_val135.yaml (the proxy
# of the shipped dev100 pair's last stage) started from the recipe's file instead of
# lmo_lite0_n_direct_long/last.pt, whose checkpoint is no longer on this machine:
#   mkdir -p runs/init && git show b2aa8cf:models/bislim6d_lmo_lite0.onnx \
#       > runs/init/bislim6d_lmo_lite0_b2aa8cf.onnx
# Everything else equal. It runs beside the variant, and the two are scored the same way;
# the decision rule is in the variant's file.
# Run: bislim6d train configs/ablation/lmo_lite0_n_recipe_qat18_plus_val135.yaml --no-val
#   --out runs/train/lmo_lite0_n_recipe_qat18_plus_val135
name: lmo_lite0_n_recipe_qat18_plus_val135
network: bislim
size: n
backbone: efficientnet-lite0
input_size: [480, 640]      # (H, W): 640x480 images at scale 1
crop_size: [320, 320]       # training windows at that scale, around a random object
class_names: [ape, can, cat, driller, duck, eggbox, glue, holepuncher]
obj_ids: [1, 5, 6, 8, 9, 10, 11, 12]
data:
  train:
    - {root: ../../../data_synth/lmo_table, weight: 0.5}
    - {root: ../../../shared/data/lmo, split: test, split_file: ../../../shared/data/lmo/splits/train_blocks.txt, weight: 0.3125}
    - {root: ../../../shared/data/lmo, split: test, split_file: ../splits/val_blocks_135.txt, weight: 0.1875}
  val: {root: ../../../shared/data/lmo, split: test, split_file: ../splits/val_blocks_24.txt}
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
init: ../../runs/init/bislim6d_lmo_lite0_b2aa8cf.onnx
direct_pose: true
