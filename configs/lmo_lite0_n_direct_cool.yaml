# A cooler continuation of the recipe (issue 18). The chain's longer fp32 stages each paid
# (56 -> 86 -> 136 epochs: 7.9 -> 14.2 -> 21.7 fp32 ADD(-S) on val_blocks), but 40 more at a
# restarted lr of 3e-4 with 2400 new renders lost depth (direct_more_val_blocks.md: 17.7
# INT8). This tests more epochs alone: 30 fp32 epochs at lr 1e-4 (warm-up + cosine) on the
# long stage's own data (the seed-0 table-top renders 0.5, train_blocks 0.5), from the
# recipe's fp32 file (runs/init/bislim6d_lmo_lite0_b2aa8cf.onnx, made as in
# configs/lmo_lite0_n_direct_more.yaml), then the recipe's 6-epoch QAT stage
# (configs/lmo_lite0_n_direct_cool_qat.yaml). Twins on all 100 dev frames from the shipped
# fp32 file: configs/lmo_lite0_n_direct_cool_dev100.yaml, then _cool_qat_dev100.yaml.
# Fixed before any of the four runs was scored (2026-12-24): no validation while training;
# the last epoch of _cool_qat exported in INT8 (--int8 --calib TRAIN_BLOCKS_DIR
# --calib-count 50) and scored once on all of val_blocks (--pose fused --max-per-class 1
# --conf 0.45, the shipped threshold), beside the recipe's INT8 file (`git show
# b2aa8cf:models/bislim6d_lmo_lite0_int8.onnx`) scored the same way (its first scoring at
# 0.45 on all 50 frames). Rule: the _cool_qat_dev100 pair
# replaces the shipped files (with conf_threshold 0.45 and max_per_class 1) if the variant's
# mean ADD(-S) is at least the recipe's + 2.0, the instances where exactly one of the two
# is right favour the variant at one-sided sign-test p <= 0.10, and the twin's INT8 file
# makes at most 0.90 false detections per frame on ../data_synth/cat_only_s100 at 0.45
# (benchmarks/false_detections.py); otherwise nothing ships.
# Run: bislim6d train configs/lmo_lite0_n_direct_cool.yaml --no-val --out runs/train/lmo_lite0_n_direct_cool
name: lmo_lite0_n_direct_cool
network: bislim
size: n
backbone: efficientnet-lite0
input_size: [480, 640]      # (H, W): 640x480 images at scale 1
crop_size: [320, 320]       # training windows at that scale, around a random object
class_names: [ape, can, cat, driller, duck, eggbox, glue, holepuncher]
obj_ids: [1, 5, 6, 8, 9, 10, 11, 12]
data:
  train:
    - {root: ../../data_synth/lmo_table, weight: 0.5}
    - {root: ../../shared/data/lmo, split: test, split_file: ../../shared/data/lmo/splits/train_blocks.txt, weight: 0.5}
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
  epochs: 30
  epoch_size: 512
  batch_size: 8
  optimizer: adamw
  lr: 0.0001
  freeze_blocks: 6
  warmup_epochs: 1
  ema_decay: 0.999
  workers: 1
  threads: 1
  val_every: 4
out: runs/train
init: ../runs/init/bislim6d_lmo_lite0_b2aa8cf.onnx
direct_pose: true
