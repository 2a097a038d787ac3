# A longer last stage for the dev100 pair (issue 18), fixed before it runs: the proxy
# configs/ablation/lmo_lite0_n_direct_long_qat_plus_val135.yaml (the QAT stage with
# val_blocks' blocks 1, 3, 5 added) at 18 epochs instead of 6, so that the added real
# frames are seen three times as often; everything else equal (the cosine spans the 18).
# Scored once like it, INT8 --pose fused --max-per-class 1 on configs/splits/val_blocks_24.txt.
# Decision rule, fixed before the score: if its ADD(-S) there is at least 24.5 (one point
# above the 6-epoch proxy's 23.5), configs/lmo_lite0_n_direct_long_qat18_dev100.yaml runs
# and its pair replaces the shipped dev100 files unscored; otherwise they stay.
# Run: bislim6d train configs/ablation/lmo_lite0_n_direct_long_qat18_plus_val135.yaml --no-val
#   --out runs/train/lmo_lite0_n_direct_long_qat18_plus_val135
name: lmo_lite0_n_direct_long_qat18_plus_val135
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
init: ../../runs/train/lmo_lite0_n_direct_long/last.pt
direct_pose: true
