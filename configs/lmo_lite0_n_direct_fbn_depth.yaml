# The fixed-BatchNorm continuation (configs/lmo_lite0_n_direct_fbn.yaml) with three times
# the depth term's weight (loss.l_depth 2 -> 6), issue 18. Why: the recipe's depth error is
# scatter, not bias (benchmarks/results/error_breakdown_recipe_int8_val_blocks.md: depth
# ratio quartiles 0.972 / 1.006 / 1.045 on val_blocks), and even on the train_blocks frames
# it trained on the depth stays 2.0% off at the median, which alone keeps ADD(-S) at 51.1%
# where the true depth gives 99.4% (error_breakdown_recipe_int8_train_blocks.md): the
# depth is underfit. Fusing a cluster's cells differently does not help (median, leader or
# cells down to 0.1: 1.92-2.60% median error against 2.03% on train_blocks;
# benchmarks/results/depth_fusion_recipe_int8_train_blocks.md), so the network itself
# must size objects better. This run: the fbn recipe (20 fp32 epochs at lr 1e-4 from the recipe's
# fp32 file, BatchNorms fixed, same data, then 6 QAT epochs,
# configs/lmo_lite0_n_direct_fbn_depth_qat.yaml) with l_depth 6, on 2 threads. No dev100
# twin in this session (no CPU time left for it). Fixed before the run was scored
# (2026-12-24 06:00 UTC): no validation while training; the last epoch of _fbn_depth_qat
# exported in INT8 (--int8 --calib TRAIN_BLOCKS_DIR --calib-count 50) and scored once on
# all of val_blocks (--pose fused --max-per-class 1 --conf 0.45 --threads 1). Rule: if its
# mean ADD(-S) is at least the recipe INT8 file's + 2.0 on the same CPU (2-core AMD EPYC
# with AVX2: 20.0 -> 22.0) and the instances where exactly one of the two is right favour
# it at one-sided sign-test p <= 0.10 (benchmarks/paired.py), l_depth 6 becomes the recipe
# of the next dev100 twin (its false detections checked as before); otherwise l_depth
# stays 2. Paired against the fbn run's INT8 file too (what the weight alone did).
# Run: bislim6d train configs/lmo_lite0_n_direct_fbn_depth.yaml --no-val --out runs/train/lmo_lite0_n_direct_fbn_depth
name: lmo_lite0_n_direct_fbn_depth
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
  threads: 2
  val_every: 4
  fixed_batchnorm: true
out: runs/train
init: ../runs/init/bislim6d_lmo_lite0_b2aa8cf.onnx
direct_pose: true
