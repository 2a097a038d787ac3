# Does the last stage gain from 18 more QAT epochs? (issue 18, 2026-12-23 night; fixed
# before it runs.) Going from 6 to 18 epochs raised the earlier proxy 23.5 -> 26.2, so this
# continues the reference proxy (configs/ablation/lmo_lite0_n_recipe_qat18_plus_val135.yaml,
# 28.2 ADD(-S) INT8 on val_blocks_24 at 0.45, benchmarks/results/real_share.md) for 18 more
# epochs of the same data and settings, the cosine from lr 1e-4 again. It starts from that
# run's fp32 export:
#   bislim6d export runs/train/lmo_lite0_n_recipe_qat18_plus_val135/last.pt
#       --out runs/init/lmo_lite0_n_recipe_qat18_plus_val135.onnx
# Scored like it: the last epoch exported with --int8 --calib TRAIN_BLOCKS_DIR
# --calib-count 50, the INT8 file scored once with bislim6d eval ... --split-file
# configs/splits/val_blocks_24.txt --pose fused --max-per-class 1 --conf 0.45, and its false
# detections per frame at 0.45 on the 60 cat-only renders (benchmarks/false_detections.py).
# Decision rule, fixed before the score: if its ADD(-S) is at least 29.7 (the reference's
# 28.2 + 1.5) and its false detections per frame at most 0.90 (the reference's 0.70 + 0.2),
# configs/lmo_lite0_n_direct_long_qat36_dev100.yaml (the shipped fp32 file + the same 18
# epochs on all 100 dev frames) runs and its pair replaces the shipped files unscored;
# otherwise nothing ships.
# Run: bislim6d train configs/ablation/lmo_lite0_n_recipe_qat36_plus_val135.yaml --no-val
#   --out runs/train/lmo_lite0_n_recipe_qat36_plus_val135
name: lmo_lite0_n_recipe_qat36_plus_val135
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
init: ../../runs/init/lmo_lite0_n_recipe_qat18_plus_val135.onnx
direct_pose: true
