# Direct pose heads (issue 19) on the candidate LM-O network: configs/lmo_lite0_n.yaml with
# the 7 direct pose channels per predictor (allocentric rotation, log depth;
# runtime/direct.py), fine-tuned jointly with the keypoint loss from that recipe's
# 56-epoch checkpoint (benchmarks/results/accuracy_levers.md; its keypoint, confidence and
# class channels are loaded, the direct channels start from their initialisation).
# Fixed before the run was scored: 30 epochs at lr 5e-4, no validation while training,
# the last epoch exported and scored once on val_blocks with --pose pnp, direct and fused
# (benchmarks/results/direct_pose.md).
# The init file is made by: bislim6d train configs/lmo_lite0_n.yaml --no-val
# --out runs/train/lmo_lite0_n_56 (32 epochs), resumed with --set schedule.epochs=56
# --resume (its EMA weights are loaded).
name: lmo_lite0_n_direct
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
  lr: 0.0005
  freeze_blocks: 6
  warmup_epochs: 1
  ema_decay: 0.999
  workers: 1
  threads: 1
  val_every: 4
out: runs/train
init: ../runs/train/lmo_lite0_n_56/last.pt
direct_pose: true
