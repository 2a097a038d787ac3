# A second draw of configs/lmo_lite0_n_direct_fbn_depth.yaml (issue 18): the same
# fixed-BatchNorm continuation with loss.l_depth 6 from the recipe's fp32 file, the same
# data and renders, another training seed (schedule.seed 1: window sampling, augmentation
# and occluders), 1 thread. Why: the first draw scored 22.7 INT8 ADD(-S) on val_blocks
# against the recipe's 20.0 on a 2-core AVX2 EPYC at paired p 0.106, where its rule asked
# for 0.10 (benchmarks/results/fbn_depth_continuation.md). A second draw tells whether the
# heavier depth loss is a lever or the first draw's luck. Its dev100 twin
# (configs/lmo_lite0_n_direct_fbn_depth_dev100.yaml, then
# configs/lmo_lite0_n_direct_fbn_depth_qat_dev100.yaml) trains beside it.
# Fixed before either run was scored (2026-12-24 08:35 UTC): no validation while
# training; the last epoch of _fbn_depth_qat_seed1 exported in INT8 (--int8 --calib
# TRAIN_BLOCKS_DIR --calib-count 50) and scored once on all of val_blocks (--pose fused
# --max-per-class 1 --conf 0.45 --threads 1), beside the recipe's INT8 file scored the same
# way on the same CPU (85.2 / 25.9 / 20.0 / 8.8 on the AVX2 EPYC). Rule: the
# _fbn_depth_qat_dev100 pair replaces the shipped files if this draw's mean ADD(-S) is at
# least the recipe's + 2.0 (22.0), the instances where exactly one of the two is right
# favour it at one-sided sign-test p <= 0.10 (benchmarks/paired.py), and the twin's INT8
# file makes at most 0.90 false detections per frame on ../data_synth/cat_only_s100 at
# 0.45 (benchmarks/false_detections.py); otherwise nothing ships and l_depth stays 2.
# Both draws at or above 22.0 is what the rule asks of the lever as a whole.
# A third file, fixed in the same way before any of them is scored (2026-12-24 08:40 UTC):
# the element-wise mean of the two draws' last QAT EMA weights (`bislim6d average
# runs/train/lmo_lite0_n_direct_fbn_depth_qat/last.pt
# runs/train/lmo_lite0_n_direct_fbn_depth_qat_seed1/last.pt --out SOUP.pt`; both start from
# one file with their BatchNorms fixed, so their statistics are equal), exported and scored
# as above, once. Rule: if its ADD(-S) is at least 22.0, at least each draw's, and favours
# it over the recipe at p <= 0.10, the shipped candidate is instead the mean of two dev100
# draws (the twin below and the same twin with schedule.seed 1), if its INT8 file passes the
# same false-detection bound.
# Run: bislim6d train configs/lmo_lite0_n_direct_fbn_depth_seed1.yaml --no-val --out runs/train/lmo_lite0_n_direct_fbn_depth_seed1
name: lmo_lite0_n_direct_fbn_depth_seed1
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
  l_depth: 6.0
schedule:
  epochs: 20
  epoch_size: 512
  batch_size: 8
  optimizer: adamw
  lr: 0.0001
  freeze_blocks: 6
  warmup_epochs: 1
  ema_decay: 0.999
  workers: 1
  threads: 1
  seed: 1
  val_every: 4
  fixed_batchnorm: true
out: runs/train
init: ../runs/init/bislim6d_lmo_lite0_b2aa8cf.onnx
direct_pose: true
