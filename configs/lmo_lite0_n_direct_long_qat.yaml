# Quantization-aware fine-tune of the long direct-pose run (issue 18's INT8 speed and
# accuracy, issue 21's INT8): configs/lmo_lite0_n_direct_long.yaml's last checkpoint (EMA
# weights) trained 6 more epochs with the INT8 export's rounding simulated in the forward
# pass (schedule.quantization_aware, export/fake_quant.py), a warm-up of half an epoch and
# a cosine from lr 1e-4, everything else equal. The recipe (epochs, lr) was fixed on the
# 56-epoch checkpoint and the selection sets (train_blocks, rendered sequences;
# benchmarks/results/int8_calibration_qat56.md) before this run.
# Fixed before the run was scored: no validation while training; the last epoch exported
# in fp32 and INT8 (--int8 --calib TRAIN_BLOCKS_DIR --calib-count 50, MinMax), the INT8
# file scored once on val_blocks with --pose fused --max-per-class 1. Decision rule, fixed
# before the score: the pair replaces the shipped files if the INT8 file scores above
# 19.1 ADD(-S) without refinement (the shipped file's figure on unseen frames) and runs at
# 40 FPS or more end to end (bislim6d benchmark, 2 threads, onnxruntime); INT8 is then the
# default precision, the fp32 file ships beside it.
# The init file is made by the commands in configs/lmo_lite0_n_direct_long.yaml, then
# bislim6d train configs/lmo_lite0_n_direct_long.yaml --no-val --out runs/train/lmo_lite0_n_direct_long
name: lmo_lite0_n_direct_long_qat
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
  epochs: 6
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
init: ../runs/train/lmo_lite0_n_direct_long/last.pt
direct_pose: true
