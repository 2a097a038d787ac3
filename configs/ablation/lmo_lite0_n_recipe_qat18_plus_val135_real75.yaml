# A larger share of real frames in the last stage (issue 18, 2026-12-23 night), fixed before
# it runs. configs/ablation/lmo_lite0_n_recipe_qat18_plus_val135.yaml with the renders'
# weight 0.5 -> 0.25 and the real frames' 0.5 -> 0.75 (train_blocks and val_blocks' blocks
# 1, 3, 5 in the same 5:3 ratio); everything else equal. Why: the longer render-heavy stage
# (configs/lmo_lite0_n_direct_more.yaml) lowered val_blocks ADD(-S) with depth errors up,
# while seeing the real frames three times as often (6 -> 18 QAT epochs) raised the proxy
# 23.5 -> 26.2: the network's depth learnt on renders does not carry over, the real frames'
# does.
# Scoring, the same for both runs: the last epoch exported with --int8 --calib
# TRAIN_BLOCKS_DIR --calib-count 50; the INT8 file scored once with bislim6d eval ...
# --split-file configs/splits/val_blocks_24.txt --pose fused --max-per-class 1 --conf 0.45
# (the shipped threshold), and its false detections per frame at 0.45 on the 60 cat-only
# renders (python benchmarks/false_detections.py FILE --set ../data_synth/cat_only_s100
# --conf 0.45 --threads 2 --name real_share_false).
# Decision rule, fixed before either score: the variant wins if its ADD(-S) is at least
# the reference's + 1.5 and at least 27.7 (the old proxy's 26.2 + 1.5), and its false
# detections per frame on the cat-only renders at most the reference's + 0.2. Then
# configs/lmo_lite0_n_recipe_qat18_dev100_real75.yaml (the same stage on all 100 dev
# frames) runs and its pair replaces the shipped dev100 files unscored; otherwise nothing
# ships.
# Run: bislim6d train configs/ablation/lmo_lite0_n_recipe_qat18_plus_val135_real75.yaml --no-val
#   --out runs/train/lmo_lite0_n_recipe_qat18_plus_val135_real75
name: lmo_lite0_n_recipe_qat18_plus_val135_real75
network: bislim
size: n
backbone: efficientnet-lite0
input_size: [480, 640]      # (H, W): 640x480 images at scale 1
crop_size: [320, 320]       # training windows at that scale, around a random object
class_names: [ape, can, cat, driller, duck, eggbox, glue, holepuncher]
obj_ids: [1, 5, 6, 8, 9, 10, 11, 12]
data:
  train:
    - {root: ../../../data_synth/lmo_table, weight: 0.25}
    - {root: ../../../shared/data/lmo, split: test, split_file: ../../../shared/data/lmo/splits/train_blocks.txt, weight: 0.46875}
    - {root: ../../../shared/data/lmo, split: test, split_file: ../splits/val_blocks_135.txt, weight: 0.28125}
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
