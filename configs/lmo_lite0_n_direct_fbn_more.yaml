# The fixed-BatchNorm continuation (configs/lmo_lite0_n_direct_fbn.yaml) with twice the
# renders: the card's next step says more data is what is left, and the one earlier run
# with more renders (configs/lmo_lite0_n_direct_more.yaml: seed-0 and seed-1 renders, lr
# 3e-4, 40 epochs, 17.7 INT8 ADD(-S)) had moving BatchNorms, which cost the fine-tunes
# from an ONNX file their accuracy (benchmarks/results/fixed_batchnorm.md). This run: the
# fbn recipe (20 fp32 epochs at lr 1e-4 from the recipe's fp32 file, BatchNorms fixed,
# then 6 QAT epochs, configs/lmo_lite0_n_direct_fbn_more_qat.yaml) with the renders of
# seed 0 and seed 1 at 0.25 each (train_blocks 0.5, as before):
#   bislim6d synth ../shared/data/lmo/models ../data_synth/lmo_table_s1 --n 2400 --seed 1 \
#       --camera ../shared/data/lmo/camera.json --backgrounds ../shared/data/backgrounds --scene tabletop
# Twins on all 100 dev frames from the shipped fp32 file: _fbn_more_dev100, then
# _fbn_more_qat_dev100. Fixed before any of the four runs was scored (2026-12-24 05:45
# UTC): no validation while training; the last epoch of _fbn_more_qat exported in INT8
# (--int8 --calib TRAIN_BLOCKS_DIR --calib-count 50) and scored once on all of val_blocks
# (--pose fused --max-per-class 1 --conf 0.45 --threads 1). Rule (the fbn run's): the
# _fbn_more_qat_dev100 pair replaces the shipped files (with conf_threshold 0.45 and
# max_per_class 1) if the variant's mean ADD(-S) is at least the recipe INT8 file's + 2.0
# on the same CPU (2-core AMD EPYC with AVX2: 20.0 -> 22.0), the instances where exactly
# one of the two is right favour the variant at one-sided sign-test p <= 0.10
# (benchmarks/paired.py), and the twin's INT8 file makes at most 0.90 false detections per
# frame on ../data_synth/cat_only_s100 at 0.45 (benchmarks/false_detections.py); otherwise
# nothing ships. Paired against the fbn run's INT8 file too (what the renders alone did).
# Run: bislim6d train configs/lmo_lite0_n_direct_fbn_more.yaml --no-val --out runs/train/lmo_lite0_n_direct_fbn_more
name: lmo_lite0_n_direct_fbn_more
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
    - {root: ../../data_synth/lmo_table_s1, weight: 0.25}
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
  val_every: 4
  fixed_batchnorm: true
out: runs/train
init: ../runs/init/bislim6d_lmo_lite0_b2aa8cf.onnx
direct_pose: true
